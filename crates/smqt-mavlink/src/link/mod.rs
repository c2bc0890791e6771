//! One MAVLink 2 link per vehicle (or mocap bridge): framing out, filtering in, signing, counters.
//!
//! **Out.** [`Framer`] serialises a message into a [`FrameBuf`] (MAVLink 2, our system and
//! component id, the link's sequence number, signed when a key is configured), on the stack:
//! nothing here allocates, so the control tick can frame its setpoints.
//!
//! **In.** Every datagram (UDP) or byte chunk (TCP, serial) goes through [`Inbound`], which
//! keeps a frame only if all of these hold, and otherwise drops it and **counts** why
//! ([`LinkCounters`]):
//! 1. it came from the link's peer address (UDP: the configured one for `udpout`, the locked
//!    one for `udpin`) — else `wrong_address` (the whole datagram);
//! 2. it is a well-formed MAVLink 2 frame (start byte 0xFD, known incompatibility flags, the
//!    length fits) — else `malformed` (MAVLink 1 frames count here too);
//! 3. its CRC-16/MCRF4XX with the message's CRC_EXTRA matches — else `crc_error`;
//! 4. its sender is the configured system id — else `foreign_system`;
//! 5. with signing on: it is signed (`unsigned`), its SHA-256/48 signature over the frame with
//!    our 32-byte key matches (`bad_signature`), and its 48-bit timestamp is newer than the last
//!    one of its stream (link id, system, component) (`replayed`) — MAVLink's signing rules,
//!    <https://mavlink.io/en/guide/message_signing.html>;
//! 6. the common dialect knows the message and its payload decodes — else `unknown_message`.
//!
//! Scanning goes on after a bad frame (one byte past its start), so garbage in front of a good
//! frame costs only the garbage. A datagram is read whole ([`Inbound::accept`]: a frame cut at
//! its end is `malformed`); a byte stream ([`Inbound::accept_stream`]) keeps a frame cut at the
//! end of a read in a [`StreamBuf`] of [`STREAM_BUF`] bytes until the rest arrives, so frames
//! split across reads are whole again ([`split_stream`], the one stream-framing rule, also the
//! SITL's). A cut frame is at most [`MAX_FRAME`] − 1 bytes, so the buffer never fills; a false
//! start in garbage (a 0xFD whose "header" claims a long frame) holds the frames behind it back
//! until that many bytes have come and its CRC fails: at most [`MAX_FRAME`] bytes of delay.
//!
//! **Transports** ([`Transport`]; the URL forms in [`url`]): `udpout://` ([`udp::UdpOut`]: sends
//! to the configured address, accepts datagrams from it only), `udpin://` ([`udp::UdpIn`]: binds
//! and listens; the first datagram holding an accepted frame — right system id, and signed with
//! our key when signing is on — locks its sender's address in for the life of the link; we reply
//! there; every other address is then `wrong_address`; before the lock nothing is sent and each
//! frame not sent is counted `no_peer`), `tcp://` ([`tcp::TcpTransport`]: a client connection,
//! connected once with a bounded timeout), `serial://` ([`serial::SerialTransport`]). A lost
//! connection (TCP: closed by the peer, a read or write error, a send queue full) is kept as the
//! link's [`Link::lost`] reason; every later send fails with it (counted `send_errors`), and no
//! frame arrives, so the flight's link timeout aborts it (there is no reconnection).
//! [`Link`] puts a transport, a framer, the inbound filter and the 1-Hz heartbeat together.
//!
//! **Keys** come from a file only ([`SigningKey::from_file`]): 32 raw bytes or 64 hex digits.
//! There is no way to give a key as a command-line value.

pub mod serial;
pub mod stream;
pub mod tcp;
pub mod udp;
pub mod url;

pub use stream::{extent, split_stream, Extent, StreamBuf, STREAM_BUF};
pub use url::{Endpoint, ACCEPTED_FORMS, MAX_BAUD};

use std::io;
use std::net::SocketAddr;
use std::path::Path;
use std::time::SystemTime;

use mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
};
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, MessageData};

/// Largest MAVLink 2 frame (bytes): 10 header + 255 payload + 2 CRC + 13 signature.
pub const MAX_FRAME: usize = 280;
/// MAVLink 2 start byte.
const STX_V2: u8 = 0xFD;
/// MAVLink 1 start byte.
const STX_V1: u8 = 0xFE;
/// Incompatibility flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;
/// Header bytes after the start byte.
const HEADER_LEN: usize = 9;
/// Signature block: link id (1) + timestamp (6) + signature (6).
const SIGNATURE_LEN: usize = 13;

/// One framed message, ready to send.
#[derive(Clone, Copy)]
pub struct FrameBuf {
    bytes: [u8; MAX_FRAME],
    len: usize,
}

impl Default for FrameBuf {
    fn default() -> Self {
        Self {
            bytes: [0; MAX_FRAME],
            len: 0,
        }
    }
}

impl core::fmt::Debug for FrameBuf {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "FrameBuf({} bytes)", self.len)
    }
}

impl FrameBuf {
    /// The frame's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or(&[])
    }
}

/// The largest signing key file read (bytes): 64 hex digits and a little whitespace.
pub const KEY_FILE_MAX: u64 = 4096;

/// A MAVLink 2 signing key (32 bytes), read from a file.
#[derive(Clone)]
pub struct SigningKey([u8; 32]);

impl core::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

impl SigningKey {
    /// The key from raw bytes.
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// The raw bytes (for a signer that takes them, e.g. the SITL's endpoints).
    pub fn to_bytes(&self) -> [u8; 32] {
        self.0
    }

    /// Reads a key file: exactly 32 bytes, or 64 hexadecimal digits (surrounding whitespace
    /// ignored). The error never contains key material.
    pub fn from_file(path: &Path) -> Result<Self, String> {
        // the one bounded read of every input file (smqt_sim::input_file); a key is 32 raw bytes
        // or 64 hex digits with some whitespace, so more than KEY_FILE_MAX bytes is not a key
        let data = smqt_sim::input_file::read_bytes(path, smqt_sim::input_file::Kind::Text)
            .map_err(|e| format!("cannot read signing key file: {e}"))?;
        if data.len() as u64 > KEY_FILE_MAX {
            return Err(format!(
                "signing key file {}: too large (more than {KEY_FILE_MAX} bytes; a key is 32 raw bytes or 64 hex digits)",
                path.display()
            ));
        }
        if let Ok(raw) = <[u8; 32]>::try_from(data.as_slice()) {
            return Ok(Self(raw));
        }
        let text = core::str::from_utf8(&data).unwrap_or("").trim();
        if text.len() == 64 && text.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut key = [0u8; 32];
            for (k, pair) in key.iter_mut().zip(text.as_bytes().chunks(2)) {
                let s = core::str::from_utf8(pair).unwrap_or("00");
                *k = u8::from_str_radix(s, 16).unwrap_or(0);
            }
            return Ok(Self(key));
        }
        Err(format!(
            "signing key file {}: expected 32 raw bytes or 64 hex digits ({} bytes read)",
            path.display(),
            data.len()
        ))
    }
}

/// MAVLink signing time: 10 µs units since 2015-01-01 00:00 UTC (48 bits used).
pub fn signing_timestamp_now() -> u64 {
    let us = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_micros())
        .unwrap_or(0);
    u64::try_from(us.saturating_sub(1_420_070_400_000_000) / 10).unwrap_or(u64::MAX)
}

/// Our side of a link: system and component id, sequence number, optional signing.
#[derive(Clone, Debug)]
pub struct Framer {
    /// Our system id (a ground station: 255 by convention; smqt default 245).
    pub system_id: u8,
    /// Our component id (`MAV_COMP_ID_ONBOARD_COMPUTER` = 191 by default).
    pub component_id: u8,
    sequence: u8,
    signing: Option<(SigningKey, u8, u64)>,
}

impl Framer {
    /// A framer sending as `system_id`/`component_id`, unsigned.
    pub fn new(system_id: u8, component_id: u8) -> Self {
        Self {
            system_id,
            component_id,
            sequence: 0,
            signing: None,
        }
    }

    /// Signs every frame with `key` on `link_id`.
    pub fn with_signing(mut self, key: SigningKey, link_id: u8) -> Self {
        self.signing = Some((key, link_id, 0));
        self
    }

    /// Frames `data` into `out` (MAVLink 2; signed when configured). Allocation-free.
    pub fn frame<D: MessageData>(&mut self, data: &D, out: &mut FrameBuf) {
        let mut raw = MAVLinkV2MessageRaw::new();
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        if self.signing.is_some() {
            // the CRC covers the flags: set them before serialising
            *raw.incompatibility_flags_mut() = IFLAG_SIGNED;
        }
        raw.serialize_message_data(header, data);
        if let Some((key, link_id, last)) = &mut self.signing {
            let ts = signing_timestamp_now().max(*last + 1);
            *last = ts;
            *raw.signature_link_id_mut() = *link_id;
            raw.signature_timestamp_bytes_mut()
                .copy_from_slice(&ts.to_le_bytes()[..6]);
            let mut sig = [0u8; 6];
            raw.calculate_signature(&key.0, &mut sig);
            raw.signature_value_mut().copy_from_slice(&sig);
        }
        let bytes = raw.raw_bytes();
        out.len = bytes.len();
        if let Some(dst) = out.bytes.get_mut(..bytes.len()) {
            dst.copy_from_slice(bytes);
        }
    }
}

/// Why inbound frames were dropped, and how many were kept. Monotone counts since the link
/// opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkCounters {
    /// Datagrams or chunks received (before any check).
    pub datagrams: u64,
    /// Frames accepted.
    pub accepted: u64,
    /// Datagrams from an address other than the link's peer (`udpout`: the configured one;
    /// `udpin`: the one locked in), dropped whole.
    pub wrong_address: u64,
    /// Frames or bytes that are not a MAVLink 2 frame (including MAVLink 1).
    pub malformed: u64,
    /// Frames with a bad checksum.
    pub crc_error: u64,
    /// Frames from another system id.
    pub foreign_system: u64,
    /// Unsigned frames with signing required.
    pub unsigned: u64,
    /// Frames whose signature does not match our key.
    pub bad_signature: u64,
    /// Signed frames whose timestamp is not newer than their stream's last one.
    pub replayed: u64,
    /// Frames of a message the common dialect does not know (or whose payload does not decode).
    pub unknown_message: u64,
    /// Frames sent.
    pub sent: u64,
    /// Sends that failed (the OS refused it, or the connection is lost: [`Link::lost`]).
    pub send_errors: u64,
    /// Frames not sent because a listening link (`udpin`) has no peer locked in yet.
    pub no_peer: u64,
}

impl LinkCounters {
    /// Every dropped frame or datagram.
    pub fn dropped(&self) -> u64 {
        self.wrong_address
            + self.malformed
            + self.crc_error
            + self.foreign_system
            + self.unsigned
            + self.bad_signature
            + self.replayed
            + self.unknown_message
    }
}

/// A frame that passed every check.
#[derive(Clone, Debug)]
pub struct Accepted {
    /// Sender system id.
    pub system_id: u8,
    /// Sender component id.
    pub component_id: u8,
    /// The message.
    pub message: MavMessage,
}

/// The most signing streams remembered per link (link id × component of the one system).
const MAX_STREAMS: usize = 16;

/// Which sender addresses a link's filter takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeerRule {
    /// Any (a connected stream: TCP, serial; or no address known, as in tests).
    Any,
    /// Only this one (`udpout`).
    Fixed(SocketAddr),
    /// The sender of the first datagram with an accepted frame, then only it (`udpin`).
    LockFirst,
}

/// The inbound filter of one link (module doc): its peer, signing state, counters.
#[derive(Clone, Debug)]
pub struct Inbound {
    /// The only address accepted (UDP: configured, or locked in by [`PeerRule::LockFirst`]);
    /// `None`: any (a stream; or a listening link before its lock).
    pub peer: Option<SocketAddr>,
    /// The first accepted datagram's sender becomes `peer` (`udpin`).
    pub lock_first: bool,
    /// The only system id accepted.
    pub system_id: u8,
    key: Option<SigningKey>,
    /// (link id, component id, last timestamp) per stream; fixed size, no allocation.
    streams: [(u8, u8, u64); MAX_STREAMS],
    stream_count: usize,
    /// Counters.
    pub counters: LinkCounters,
}

impl Inbound {
    /// A filter accepting `system_id` from `peer`; with a key, signed frames only.
    pub fn new(peer: Option<SocketAddr>, system_id: u8, key: Option<SigningKey>) -> Self {
        let rule = peer.map_or(PeerRule::Any, PeerRule::Fixed);
        Self::with_rule(rule, system_id, key)
    }

    /// A filter accepting `system_id` from the addresses `rule` allows.
    pub fn with_rule(rule: PeerRule, system_id: u8, key: Option<SigningKey>) -> Self {
        Self {
            peer: match rule {
                PeerRule::Fixed(p) => Some(p),
                PeerRule::Any | PeerRule::LockFirst => None,
            },
            lock_first: rule == PeerRule::LockFirst,
            system_id,
            key,
            streams: [(0, 0, 0); MAX_STREAMS],
            stream_count: 0,
            counters: LinkCounters::default(),
        }
    }

    /// Checks every frame of one datagram from `from` (module doc) and calls `on_frame` for each
    /// accepted one; a frame cut by the datagram's end is `malformed`. A listening filter
    /// ([`PeerRule::LockFirst`]) with no peer yet locks `from` in when a frame is accepted.
    /// Allocation-free.
    pub fn accept(
        &mut self,
        datagram: &[u8],
        from: Option<SocketAddr>,
        mut on_frame: impl FnMut(Accepted),
    ) {
        self.counters.datagrams += 1;
        if let (Some(peer), Some(from)) = (self.peer, from) {
            if peer != from {
                self.counters.wrong_address += 1;
                return;
            }
        }
        let accepted_before = self.counters.accepted;
        let mut i = 0usize;
        let mut junk = false;
        while let Some(rest) = datagram.get(i..).filter(|r| !r.is_empty()) {
            let total = match extent(rest) {
                Extent::V2 { total, .. } => total,
                Extent::V1 { total } => {
                    // MAVLink 1 is not accepted: skip its frame
                    self.counters.malformed += 1;
                    i += total.min(rest.len());
                    junk = false;
                    continue;
                }
                Extent::NotAFrame => {
                    if !junk {
                        self.counters.malformed += 1;
                        junk = true;
                    }
                    i += 1;
                    continue;
                }
                Extent::ShortHeader | Extent::BadFlags => {
                    self.counters.malformed += 1;
                    junk = false;
                    i += 1;
                    continue;
                }
            };
            junk = false;
            let Some(frame) = rest.get(..total) else {
                // cut by the datagram's end
                self.counters.malformed += 1;
                i += 1;
                continue;
            };
            match self.one_frame(frame) {
                Some(accepted) => {
                    i += total;
                    if let Some(a) = accepted {
                        self.counters.accepted += 1;
                        on_frame(a);
                    }
                }
                None => i += 1,
            }
        }
        if self.lock_first && self.peer.is_none() && self.counters.accepted > accepted_before {
            self.peer = from;
        }
    }

    /// Checks the frames waiting in `buf` (one more chunk of a byte stream was read into it):
    /// whole frames are checked as in [`Inbound::accept`], garbage is skipped (one `malformed`
    /// per run, and per MAVLink 1 frame), a frame cut at the end waits in `buf` for its rest.
    /// Allocation-free.
    pub fn accept_stream(&mut self, buf: &mut StreamBuf, mut on_frame: impl FnMut(Accepted)) {
        self.counters.datagrams += 1;
        let mut junk = 0u64;
        buf.split(
            || junk += 1,
            |frame| match extent(frame) {
                Extent::V2 { .. } => match self.one_frame(frame) {
                    Some(accepted) => {
                        if let Some(a) = accepted {
                            self.counters.accepted += 1;
                            on_frame(a);
                        }
                        true
                    }
                    None => false,
                },
                // MAVLink 1 is not accepted: counted, rescanned from its next byte
                _ => {
                    self.counters.malformed += 1;
                    false
                }
            },
        );
        self.counters.malformed += junk;
    }

    /// One whole MAVLink 2 frame (`frame` holds exactly its [`extent`]): `Some(kept)` when its
    /// CRC is right (kept, or dropped and counted), `None` to rescan from the next byte (a bad
    /// CRC, counted).
    fn one_frame(&mut self, frame: &[u8]) -> Option<Option<Accepted>> {
        let signed = matches!(extent(frame), Extent::V2 { signed: true, .. });
        let mut raw = MAVLinkV2MessageRaw::new();
        if let Some(dst) = raw.as_mut_slice().get_mut(..frame.len()) {
            dst.copy_from_slice(frame);
        }
        if !raw.has_valid_crc::<MavMessage>() {
            self.counters.crc_error += 1;
            return None;
        }
        let system_id = u8::try_from(raw.system_id()).unwrap_or(0);
        let component_id = raw.component_id();
        if system_id != self.system_id {
            self.counters.foreign_system += 1;
            return Some(None);
        }
        if let Some(key) = &self.key {
            if !signed {
                self.counters.unsigned += 1;
                return Some(None);
            }
            let mut sig = [0u8; 6];
            raw.calculate_signature(&key.0, &mut sig);
            if sig != raw.signature_value() {
                self.counters.bad_signature += 1;
                return Some(None);
            }
            if !self.fresh(
                raw.signature_link_id(),
                component_id,
                raw.signature_timestamp(),
            ) {
                self.counters.replayed += 1;
                return Some(None);
            }
        }
        match MavMessage::parse(MavlinkVersion::V2, raw.message_id(), raw.payload()) {
            Ok(message) => Some(Some(Accepted {
                system_id,
                component_id,
                message,
            })),
            Err(_) => {
                self.counters.unknown_message += 1;
                Some(None)
            }
        }
    }

    /// True (and remembered) when `timestamp` is newer than its stream's last one; a new
    /// stream must not be more than a minute older than now (MAVLink's rule).
    fn fresh(&mut self, link_id: u8, component_id: u8, timestamp: u64) -> bool {
        let n = self.stream_count.min(MAX_STREAMS);
        for s in self.streams.iter_mut().take(n) {
            if s.0 == link_id && s.1 == component_id {
                if timestamp <= s.2 {
                    return false;
                }
                s.2 = timestamp;
                return true;
            }
        }
        if timestamp.saturating_add(6_000_000) < signing_timestamp_now() {
            return false;
        }
        // a new stream; when the table is full the oldest slot is reused
        let slot = if n < MAX_STREAMS {
            n
        } else {
            usize::from(link_id) % MAX_STREAMS
        };
        if let Some(s) = self.streams.get_mut(slot) {
            *s = (link_id, component_id, timestamp);
        }
        self.stream_count = (n + 1).min(MAX_STREAMS);
        true
    }
}

/// How a transport delivers bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Framing {
    /// Whole datagrams (UDP): each read is checked alone.
    Datagram,
    /// A byte stream (TCP, serial): frames may be split across reads ([`StreamBuf`]).
    Stream,
}

/// What a link sends and receives through. Every call returns at once (non-blocking sockets,
/// a 1-ms serial timeout): the control loop never waits on a link.
pub trait Transport: Send {
    /// Sends one frame (a datagram for UDP): `Ok(true)` sent (or queued, TCP), `Ok(false)` not
    /// sent because there is no peer yet (`udpin` before its lock).
    fn send(&mut self, bytes: &[u8]) -> io::Result<bool>;
    /// Receives what is there without blocking: `Ok(None)` when nothing is waiting; else the
    /// byte count in `buf` and the sender's address (UDP).
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<(usize, Option<SocketAddr>)>>;
    /// Which sender addresses the link's filter takes.
    fn peer_rule(&self) -> PeerRule;
    /// Datagrams or a byte stream.
    fn framing(&self) -> Framing {
        Framing::Datagram
    }
    /// The filter locked `peer` in (`udpin`): send there from now on.
    fn lock_peer(&mut self, _peer: SocketAddr) {}
    /// Why the connection is gone, once it is (TCP); `None` while it works.
    fn lost(&self) -> Option<&str> {
        None
    }
}

/// A GCS-style heartbeat from an onboard controller.
pub fn heartbeat() -> HEARTBEAT_DATA {
    HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    }
}

/// The heartbeat period (s).
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;

/// One link: transport, framer, inbound filter, heartbeat schedule.
pub struct Link {
    transport: Box<dyn Transport>,
    /// Our side.
    pub framer: Framer,
    /// The filter.
    pub inbound: Inbound,
    next_heartbeat_s: f64,
    buf: Box<[u8; 2048]>,
    /// A stream transport's bytes not yet framed.
    stream: Option<StreamBuf>,
    last_send_error: Option<String>,
}

impl core::fmt::Debug for Link {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Link")
            .field("peer", &self.inbound.peer)
            .field("lost", &self.transport.lost())
            .field("counters", &self.inbound.counters)
            .finish()
    }
}

impl Link {
    /// A link over `transport` accepting `peer_system_id` (signed with `key` when given, both
    /// ways).
    pub fn new(
        transport: Box<dyn Transport>,
        framer: Framer,
        peer_system_id: u8,
        key: Option<SigningKey>,
    ) -> Self {
        let inbound = Inbound::with_rule(transport.peer_rule(), peer_system_id, key);
        let stream = (transport.framing() == Framing::Stream).then(StreamBuf::default);
        Self {
            transport,
            framer,
            inbound,
            next_heartbeat_s: 0.0,
            buf: Box::new([0u8; 2048]),
            stream,
            last_send_error: None,
        }
    }

    /// Sends a framed message; a failure is counted, not returned (the link-loss timeout is
    /// what ends a flight on a dead link); a frame a listening link cannot send yet (no peer)
    /// is counted `no_peer`.
    pub fn send_frame(&mut self, frame: &FrameBuf) {
        match self.transport.send(frame.as_bytes()) {
            Ok(true) => self.inbound.counters.sent += 1,
            Ok(false) => self.inbound.counters.no_peer += 1,
            Err(e) => {
                self.inbound.counters.send_errors += 1;
                self.last_send_error = Some(e.to_string());
            }
        }
    }

    /// The OS's words for the latest failed send (e.g. "Permission denied" sending to a
    /// broadcast address), if any failed.
    pub fn last_send_error(&self) -> Option<&str> {
        self.last_send_error.as_deref()
    }

    /// Frames and sends `data`.
    pub fn send<D: MessageData>(&mut self, data: &D) {
        let mut f = FrameBuf::default();
        self.framer.frame(data, &mut f);
        self.send_frame(&f);
    }

    /// Sends a heartbeat when one is due at `now_s` (1 Hz).
    pub fn heartbeat_if_due(&mut self, now_s: f64) {
        if now_s >= self.next_heartbeat_s {
            self.send(&heartbeat());
            self.next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S;
        }
    }

    /// The peer a listening (`udpin://`) link locked in, once it has; `None` for every other
    /// link.
    pub fn locked_peer(&self) -> Option<SocketAddr> {
        if self.inbound.lock_first {
            self.inbound.peer
        } else {
            None
        }
    }

    /// Why the link's connection is gone (TCP: closed by the peer, a read or write error), once
    /// it is; `None` while it works. There is no reconnection: a lost link stays lost.
    pub fn lost(&self) -> Option<&str> {
        self.transport.lost()
    }

    /// Reads everything waiting (at most `max_datagrams` datagrams or stream chunks), calling
    /// `on_frame` per accepted frame.
    pub fn poll(&mut self, max_datagrams: usize, mut on_frame: impl FnMut(Accepted)) {
        for _ in 0..max_datagrams {
            if let Some(stream) = &mut self.stream {
                match self.transport.try_recv(stream.space()) {
                    Ok(Some((n, _))) => {
                        stream.filled(n);
                        self.inbound.accept_stream(stream, &mut on_frame);
                    }
                    Ok(None) | Err(_) => break,
                }
                continue;
            }
            match self.transport.try_recv(&mut self.buf[..]) {
                Ok(Some((n, from))) => {
                    let data = self.buf.get(..n).unwrap_or(&[]);
                    let unlocked = self.inbound.peer.is_none();
                    self.inbound.accept(data, from, &mut on_frame);
                    if let (true, Some(peer)) = (unlocked, self.inbound.peer) {
                        self.transport.lock_peer(peer);
                    }
                }
                Ok(None) | Err(_) => break,
            }
        }
    }

    /// The counters.
    pub fn counters(&self) -> LinkCounters {
        self.inbound.counters
    }
}

/// The message id of an accepted message (for logs).
pub fn message_name(m: &MavMessage) -> &'static str {
    m.message_name()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::ATTITUDE_QUATERNION_DATA;

    fn att() -> ATTITUDE_QUATERNION_DATA {
        ATTITUDE_QUATERNION_DATA {
            time_boot_ms: 5,
            q1: 1.0,
            ..Default::default()
        }
    }

    fn framed(f: &mut Framer) -> Vec<u8> {
        let mut b = FrameBuf::default();
        f.frame(&att(), &mut b);
        b.as_bytes().to_vec()
    }

    /// Our frames decode with the mavlink crate's own reader (an independent parser).
    #[test]
    fn frames_decode_with_the_crate_reader() {
        let mut f = Framer::new(9, 1);
        let bytes = framed(&mut f);
        let mut r = mavlink::MavlinkReader::new(bytes.as_slice());
        let (h, m) = r.read_message::<MavMessage>(MavlinkVersion::V2).unwrap();
        assert_eq!((h.system_id, h.component_id, h.sequence), (9, 1, 0));
        assert!(
            matches!(m, MavMessage::ATTITUDE_QUATERNION(a) if a.time_boot_ms == 5 && a.q1 == 1.0)
        );
    }

    #[test]
    fn filter_counts_every_drop() {
        let peer: SocketAddr = "127.0.0.1:5000".parse().unwrap();
        let mut inb = Inbound::new(Some(peer), 9, None);
        let mut n = 0;
        let good = framed(&mut Framer::new(9, 1));
        inb.accept(&good, Some(peer), |_| n += 1);
        assert_eq!(n, 1);
        inb.accept(&good, Some("127.0.0.1:5001".parse().unwrap()), |_| n += 1);
        assert_eq!(inb.counters.wrong_address, 1);
        inb.accept(&framed(&mut Framer::new(10, 1)), Some(peer), |_| n += 1);
        assert_eq!(inb.counters.foreign_system, 1);
        let mut bad = good.clone();
        bad[12] ^= 0x55;
        inb.accept(&bad, Some(peer), |_| n += 1);
        assert_eq!(inb.counters.crc_error, 1);
        // garbage then a good frame in one datagram: the good one is kept
        let mut mixed = vec![1, 2, 3, 0xFD];
        mixed.extend_from_slice(&good);
        inb.accept(&mixed, Some(peer), |_| n += 1);
        assert_eq!(n, 2);
        assert!(inb.counters.malformed >= 1);
        // truncated
        inb.accept(&good[..good.len() - 3], Some(peer), |_| n += 1);
        assert_eq!(n, 2);
        assert_eq!(inb.counters.accepted, 2);
    }

    #[test]
    fn signing_rejects_wrong_key_replay_and_unsigned() {
        let key = SigningKey::from_bytes([7; 32]);
        let mut inb = Inbound::new(None, 9, Some(key.clone()));
        let mut ours = Framer::new(9, 1).with_signing(key, 3);
        let mut n = 0;
        let first = framed(&mut ours);
        inb.accept(&first, None, |_| n += 1);
        assert_eq!(n, 1);
        inb.accept(&first, None, |_| n += 1);
        assert_eq!(inb.counters.replayed, 1);
        inb.accept(&framed(&mut Framer::new(9, 1)), None, |_| n += 1);
        assert_eq!(inb.counters.unsigned, 1);
        let mut wrong = Framer::new(9, 1).with_signing(SigningKey::from_bytes([8; 32]), 3);
        inb.accept(&framed(&mut wrong), None, |_| n += 1);
        assert_eq!(inb.counters.bad_signature, 1);
        inb.accept(&framed(&mut ours), None, |_| n += 1);
        assert_eq!(n, 2);
        // the crate's own signing verifier agrees with our signature
        let cfg = mavlink::SigningConfig::new([7; 32], 0, false, false);
        let data = mavlink::SigningData::from_config(cfg);
        let bytes = framed(&mut ours);
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..bytes.len()].copy_from_slice(&bytes);
        assert!(data.verify_signature(&raw));
    }

    #[test]
    fn key_file_forms() {
        let dir = std::env::temp_dir().join(format!("smqt-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let raw = dir.join("raw.key");
        std::fs::write(&raw, [5u8; 32]).unwrap();
        assert_eq!(SigningKey::from_file(&raw).unwrap().0, [5; 32]);
        let hex = dir.join("hex.key");
        std::fs::write(&hex, format!("{}\n", "0a".repeat(32))).unwrap();
        assert_eq!(SigningKey::from_file(&hex).unwrap().0, [10; 32]);
        let short = dir.join("short.key");
        std::fs::write(&short, b"abc").unwrap();
        let e = SigningKey::from_file(&short).unwrap_err();
        assert!(e.contains("3 bytes") && !e.contains("abc"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A send that fails is counted and keeps the OS's words: a socket without SO_BROADCAST
    /// sending to 255.255.255.255 (what a flight file could ask before the URL check) is refused
    /// by the kernel ("Permission denied"); `smqt fly` prints that text once per link.
    #[test]
    fn a_failing_send_keeps_its_reason() {
        let t = udp::UdpOut::open(
            SocketAddr::from(([0, 0, 0, 0], 0)),
            SocketAddr::from(([255, 255, 255, 255], 14550)),
        )
        .unwrap();
        let mut l = Link::new(Box::new(t), Framer::new(245, 191), 1, None);
        l.heartbeat_if_due(0.0);
        assert_eq!(l.counters().send_errors, 1);
        assert!(
            l.last_send_error().is_some_and(|e| !e.is_empty()),
            "{:?}",
            l.last_send_error()
        );
        // and the URL itself is refused before any socket
        assert!(Endpoint::parse("udp://255.255.255.255:14550")
            .unwrap_err()
            .contains("broadcast"));
    }
}
