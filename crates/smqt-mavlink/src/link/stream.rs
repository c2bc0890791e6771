//! MAVLink framing of a byte run: where a frame starts and how long it is ([`extent`]), and
//! splitting a byte stream (TCP, serial) into frames across reads ([`split_stream`],
//! [`StreamBuf`]) — the one stream-framing rule of the flight's links and the SITL's TCP clients.

use super::{HEADER_LEN, IFLAG_SIGNED, MAX_FRAME, SIGNATURE_LEN, STX_V1, STX_V2};

/// How long the frame at the start of a byte run is, by MAVLink's framing rule (the header's
/// payload length and flags; nothing checked yet).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Extent {
    /// The run does not start with a start byte (0xFD, 0xFE).
    NotAFrame,
    /// Too few bytes to read the header's length and flags.
    ShortHeader,
    /// A MAVLink 2 start with incompatibility flags other than "signed": unreadable.
    BadFlags,
    /// A MAVLink 2 frame of `total` bytes (10 header + payload + 2 CRC + 13 if signed).
    V2 {
        /// Its length (bytes).
        total: usize,
        /// The signed flag.
        signed: bool,
    },
    /// A MAVLink 1 frame of `total` bytes (6 header + payload + 2 CRC).
    V1 {
        /// Its length (bytes).
        total: usize,
    },
}

/// The extent of the frame starting at `rest[0]` ([`Extent`]).
pub fn extent(rest: &[u8]) -> Extent {
    match rest.first() {
        Some(&STX_V2) => {
            let (Some(&len), Some(&iflags)) = (rest.get(1), rest.get(2)) else {
                return Extent::ShortHeader;
            };
            if iflags & !IFLAG_SIGNED != 0 {
                // unknown incompatibility flags (or 32-bit system ids): must be dropped
                return Extent::BadFlags;
            }
            let signed = iflags & IFLAG_SIGNED != 0;
            Extent::V2 {
                total: 1
                    + HEADER_LEN
                    + usize::from(len)
                    + 2
                    + if signed { SIGNATURE_LEN } else { 0 },
                signed,
            }
        }
        Some(&STX_V1) => match rest.get(1) {
            Some(&len) => Extent::V1 {
                total: 6 + usize::from(len) + 2,
            },
            None => Extent::ShortHeader,
        },
        _ => Extent::NotAFrame,
    }
}

/// Splits the front of a byte stream into frames: skips bytes up to a start byte (one
/// `on_junk` per run of them), hands each whole frame (MAVLink 1 or 2, by [`extent`]) to
/// `on_frame`, which returns whether it was a frame (consumed) or not (`false`: scanning goes
/// on one byte past its start: resynchronisation). Stops at a frame cut by the end of `data`
/// and returns the bytes consumed: the caller keeps `data[consumed..]` (less than
/// [`MAX_FRAME`] bytes) for the next read. The stream-framing rule of every byte-stream reader
/// (the flight's TCP and serial links, the SITL's TCP clients).
pub fn split_stream(
    data: &[u8],
    mut on_junk: impl FnMut(),
    mut on_frame: impl FnMut(&[u8]) -> bool,
) -> usize {
    let mut i = 0usize;
    let mut junk = false;
    while let Some(rest) = data.get(i..).filter(|r| !r.is_empty()) {
        let total = match extent(rest) {
            Extent::ShortHeader => return i,
            Extent::NotAFrame | Extent::BadFlags => {
                if !junk {
                    on_junk();
                    junk = true;
                }
                i += 1;
                continue;
            }
            Extent::V2 { total, .. } | Extent::V1 { total } => total,
        };
        let Some(frame) = rest.get(..total) else {
            return i;
        };
        if on_frame(frame) {
            junk = false;
            i += total;
        } else {
            junk = true;
            i += 1;
        }
    }
    i
}

/// Size of a byte-stream link's reassembly buffer (bytes): a read fills what a cut frame
/// (< [`MAX_FRAME`]) leaves, so every read has at least `STREAM_BUF − MAX_FRAME` bytes of room.
pub const STREAM_BUF: usize = 4096;

/// The bytes of a byte-stream link not yet framed: a frame cut by the end of a read waits here
/// for its rest. Fixed size, allocated once.
#[derive(Clone)]
pub struct StreamBuf {
    bytes: Box<[u8; STREAM_BUF]>,
    len: usize,
}

impl Default for StreamBuf {
    fn default() -> Self {
        Self {
            bytes: Box::new([0; STREAM_BUF]),
            len: 0,
        }
    }
}

impl core::fmt::Debug for StreamBuf {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "StreamBuf({} bytes waiting)", self.len)
    }
}

impl StreamBuf {
    /// The free space after the waiting bytes: read into it, then [`StreamBuf::filled`].
    pub fn space(&mut self) -> &mut [u8] {
        self.bytes.get_mut(self.len..).unwrap_or(&mut [])
    }
    /// `n` bytes were read into [`StreamBuf::space`].
    pub fn filled(&mut self, n: usize) {
        self.len = (self.len + n).min(STREAM_BUF);
    }
    /// Appends `data` (as much as fits; returns how much did).
    pub fn push(&mut self, data: &[u8]) -> usize {
        let space = self.space();
        let n = data.len().min(space.len());
        if let (Some(dst), Some(src)) = (space.get_mut(..n), data.get(..n)) {
            dst.copy_from_slice(src);
        }
        self.filled(n);
        n
    }
    /// Runs [`split_stream`] over the waiting bytes and keeps only the cut tail.
    pub fn split(&mut self, on_junk: impl FnMut(), on_frame: impl FnMut(&[u8]) -> bool) {
        let data = self.bytes.get(..self.len).unwrap_or(&[]);
        let used = split_stream(data, on_junk, on_frame).min(self.len);
        self.bytes.copy_within(used..self.len, 0);
        self.len -= used;
        if self.len >= STREAM_BUF - MAX_FRAME {
            // unreachable by split_stream's rule (a cut frame is < MAX_FRAME bytes); a backstop
            // that keeps every later read possible
            self.len = 0;
        }
    }
    /// Bytes waiting.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Nothing waiting.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FrameBuf, Framer, Inbound};
    use super::*;
    use mavlink::dialects::common::ATTITUDE_QUATERNION_DATA;

    fn framed(f: &mut Framer) -> Vec<u8> {
        let mut b = FrameBuf::default();
        f.frame(
            &ATTITUDE_QUATERNION_DATA {
                time_boot_ms: 5,
                q1: 1.0,
                ..Default::default()
            },
            &mut b,
        );
        b.as_bytes().to_vec()
    }

    /// A byte stream cut anywhere gives back its frames: two frames with garbage before,
    /// between and after (a stray 0xFD with a plausible header among it), fed in chunks of every
    /// size from 1 byte to the whole, are accepted exactly twice per pass (the two put in), and
    /// the buffer is empty after each pass.
    #[test]
    fn a_stream_cut_anywhere_gives_back_its_frames() {
        let mut ours = Framer::new(9, 1);
        let (a, b) = (framed(&mut ours), framed(&mut ours));
        let mut bytes = vec![0x00, 0x55, 0xFD, 0x03];
        bytes.extend_from_slice(&a);
        bytes.extend_from_slice(&[0xFD, 0x02, 0x00, 0x11, 0x22]);
        bytes.extend_from_slice(&b);
        bytes.extend_from_slice(&[0x42, 0x43]);
        // two frames were put in (the reference is the construction)
        let crate_count = 2;
        for chunk in 1..=bytes.len() {
            let mut inb = Inbound::new(None, 9, None);
            let mut buf = StreamBuf::default();
            let mut n = 0;
            for c in bytes.chunks(chunk) {
                assert_eq!(buf.push(c), c.len());
                inb.accept_stream(&mut buf, |_| n += 1);
            }
            assert_eq!(n, crate_count, "chunk {chunk}");
            assert_eq!(inb.counters.accepted, 2, "chunk {chunk}");
            assert!(inb.counters.malformed >= 1, "chunk {chunk}");
            // the trailing garbage is not a frame start: nothing waits
            assert!(buf.is_empty(), "chunk {chunk}: {buf:?}");
        }
        // the same bytes as one datagram: also two frames (the datagram rule)
        let mut inb = Inbound::new(None, 9, None);
        let mut n = 0;
        inb.accept(&bytes, None, |_| n += 1);
        assert_eq!(n, 2);
    }

    /// A stream of endless garbage never fills the buffer: 100 kB of 0xFD-led junk with frame
    /// headers of every length, read in 1000-byte chunks, then a good frame, which is accepted.
    #[test]
    fn stream_garbage_is_bounded_and_resynchronised() {
        let mut inb = Inbound::new(None, 9, None);
        let mut buf = StreamBuf::default();
        let mut n = 0;
        let junk: Vec<u8> = (0..100_000u32)
            .map(|k| {
                if k % 7 == 0 {
                    0xFD
                } else {
                    (k * 31 % 251) as u8
                }
            })
            .collect();
        for c in junk.chunks(1000) {
            buf.push(c);
            inb.accept_stream(&mut buf, |_| n += 1);
            assert!(buf.len() < MAX_FRAME, "{}", buf.len());
        }
        assert_eq!(n, 0);
        // a cut junk header at the end claims at most MAX_FRAME bytes: the good frame, sent
        // again and again, is found within that many bytes
        let good = framed(&mut Framer::new(9, 1));
        let mut pushes = 0;
        while n == 0 && pushes < MAX_FRAME / good.len() + 2 {
            buf.push(&good);
            inb.accept_stream(&mut buf, |_| n += 1);
            pushes += 1;
        }
        assert!(n >= 1, "{:?}", inb.counters);
    }
}
