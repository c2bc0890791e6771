//! One MAVLink 2 endpoint of the SITL on a UDP socket: parsing every datagram defensively,
//! optional signing, who to answer, and counters of everything refused.
//!
//! - **Receiving.** Each datagram is scanned for CRC-valid MAVLink frames (the `mavlink` crate's
//!   reader, dialect common). A datagram with no valid frame is counted `malformed`; a valid frame
//!   whose payload does not decode is counted `malformed` too. A frame claiming the endpoint's own
//!   system id (an echo or a spoof) is counted `foreign` and dropped.
//! - **Signing** (optional, MAVLink 2 message signing with a 32-byte key): every outgoing frame is
//!   signed (link id = the endpoint's index); an incoming frame must be a signed MAVLink 2 frame
//!   (else `unsigned`), whose signature matches the key (else `bad_signature`) and whose timestamp
//!   is newer than the last accepted one of its stream (link id, system, component; else
//!   `replayed`).
//! - **Peers.** Telemetry goes to the fixed target (if configured) and to the last
//!   [`MAX_PEERS`] addresses that sent an accepted frame (a ground station that talks first is
//!   answered, as PX4 answers on its UDP ports).
//!
//! Nothing here panics on input: every length comes from the reader, every error is a count.

use std::io;
use std::net::{SocketAddr, UdpSocket};

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkReader, Message};
use mavlink::{SigningConfig, SigningData};

/// How many learned peers an endpoint answers.
pub const MAX_PEERS: usize = 4;
/// Largest datagram read (bytes): several maximal MAVLink 2 frames.
pub const MAX_DATAGRAM: usize = 4096;
/// Most datagrams drained per [`Endpoint::receive`] call (bounds one poll's work).
pub const MAX_DATAGRAMS_PER_POLL: usize = 256;

/// What an endpoint counted since it opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Datagrams read.
    pub datagrams: u64,
    /// Frames accepted and decoded.
    pub accepted: u64,
    /// Datagrams with no valid frame, or frames that did not decode.
    pub malformed: u64,
    /// Frames from our own system id, or addressed to another system (counted by the owner).
    pub foreign: u64,
    /// Unsigned frames refused (signing required).
    pub unsigned: u64,
    /// Frames whose signature does not match the key.
    pub bad_signature: u64,
    /// Correctly signed frames with an old timestamp (replays).
    pub replayed: u64,
    /// Frames sent (one per frame per destination).
    pub sent: u64,
    /// Send errors (unreachable peer, full buffer).
    pub send_errors: u64,
}

/// A decoded, accepted frame.
#[derive(Clone, Debug)]
pub struct Received {
    /// Its header (sender system and component).
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
    /// Where it came from.
    pub from: SocketAddr,
}

/// One UDP endpoint speaking as system `sysid`, component `compid`.
pub struct Endpoint {
    socket: UdpSocket,
    sysid: u8,
    compid: u8,
    seq: u8,
    target: Option<SocketAddr>,
    peers: Vec<SocketAddr>,
    signing: Option<(SigningData, [u8; 32])>,
    counters: Counters,
    buf: Vec<u8>,
}

impl Endpoint {
    /// Binds `addr` (port 0: any free port), non-blocking.
    pub fn bind(
        addr: SocketAddr,
        sysid: u8,
        compid: u8,
        target: Option<SocketAddr>,
        signing_key: Option<([u8; 32], u8)>,
    ) -> io::Result<Self> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        let signing = signing_key.map(|(key, link_id)| {
            (
                SigningData::from_config(SigningConfig::new(key, link_id, true, false)),
                key,
            )
        });
        Ok(Self {
            socket,
            sysid,
            compid,
            seq: 0,
            target,
            peers: Vec::with_capacity(MAX_PEERS),
            signing,
            counters: Counters::default(),
            buf: vec![0; MAX_DATAGRAM],
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }
    /// Our system id.
    pub fn sysid(&self) -> u8 {
        self.sysid
    }
    /// Our component id.
    pub fn compid(&self) -> u8 {
        self.compid
    }
    /// The counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }
    /// Counts a frame the owner refused as foreign (addressed to another system).
    pub fn count_foreign(&mut self) {
        self.counters.foreign += 1;
    }
    /// Whether anyone will receive what we send.
    pub fn has_destination(&self) -> bool {
        self.target.is_some() || !self.peers.is_empty()
    }

    /// Drains the socket (at most [`MAX_DATAGRAMS_PER_POLL`] datagrams) into `out`; returns how
    /// many frames were accepted.
    pub fn receive(&mut self, out: &mut Vec<Received>) -> usize {
        let mut accepted = 0;
        let mut buf = std::mem::take(&mut self.buf);
        for _ in 0..MAX_DATAGRAMS_PER_POLL {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(x) => x,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                // ICMP port unreachable from an earlier send (Linux reports it here), EINTR
                Err(_) => continue,
            };
            self.counters.datagrams += 1;
            let data = buf.get(..n).unwrap_or(&[]);
            let mut reader = MavlinkReader::new(data);
            let mut frames = 0;
            // a datagram holds at most MAX_DATAGRAM / 12 frames (12 bytes is the smallest)
            for _ in 0..(MAX_DATAGRAM / 12 + 1) {
                let Ok(raw) = reader.read_any_raw_message::<MavMessage>() else {
                    break;
                };
                frames += 1;
                if let Some(r) = self.accept(&raw, from) {
                    out.push(r);
                    accepted += 1;
                }
            }
            if frames == 0 {
                self.counters.malformed += 1;
            }
        }
        self.buf = buf;
        accepted
    }

    fn accept(&mut self, raw: &MAVLinkMessageRaw, from: SocketAddr) -> Option<Received> {
        if let Some((signing, key)) = &self.signing {
            let MAVLinkMessageRaw::V2(v2) = raw else {
                self.counters.unsigned += 1;
                return None;
            };
            if v2.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED == 0 {
                self.counters.unsigned += 1;
                return None;
            }
            if !signature_matches(v2, key) {
                self.counters.bad_signature += 1;
                return None;
            }
            if !signing.verify_signature(v2) {
                self.counters.replayed += 1;
                return None;
            }
        }
        let header = MavHeader {
            system_id: raw.system_id(),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        if header.system_id == u32::from(self.sysid) {
            self.counters.foreign += 1;
            return None;
        }
        let message = match MavMessage::parse(raw.version(), raw.message_id(), raw.payload()) {
            Ok(m) => m,
            Err(_) => {
                self.counters.malformed += 1;
                return None;
            }
        };
        self.counters.accepted += 1;
        self.learn(from);
        Some(Received {
            header,
            message,
            from,
        })
    }

    fn learn(&mut self, from: SocketAddr) {
        if Some(from) == self.target {
            return;
        }
        if let Some(pos) = self.peers.iter().position(|p| *p == from) {
            // most recent last
            let p = self.peers.remove(pos);
            self.peers.push(p);
            return;
        }
        if self.peers.len() >= MAX_PEERS {
            self.peers.remove(0);
        }
        self.peers.push(from);
    }

    /// Sends `message` (MAVLink 2, signed when signing is on) to the target and every peer.
    pub fn send(&mut self, message: &MavMessage) {
        let header = MavHeader {
            system_id: u32::from(self.sysid),
            component_id: self.compid,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut raw = MAVLinkV2MessageRaw::new();
        match &self.signing {
            Some((signing, _)) => {
                raw.serialize_message_for_signing(header, message);
                signing.sign_message(&mut raw);
            }
            None => raw.serialize_message(header, message),
        }
        let bytes = raw.raw_bytes();
        for dest in self.target.iter().chain(self.peers.iter()) {
            match self.socket.send_to(bytes, dest) {
                Ok(_) => self.counters.sent += 1,
                Err(_) => self.counters.send_errors += 1,
            }
        }
    }
}

/// The frame's signature computed with `key` equals the one it carries.
fn signature_matches(v2: &MAVLinkV2MessageRaw, key: &[u8; 32]) -> bool {
    let mut sig = [0u8; mavlink::consts::v2::SIGNATURE_VALUE_SIZE];
    v2.calculate_signature(key, &mut sig);
    sig[..] == *v2.signature_value()
}

/// Reads a signing key file: exactly 32 raw bytes, or 64 hexadecimal digits (surrounding
/// whitespace ignored) — the flight's own rule and its one bounded read
/// ([`crate::link::SigningKey::from_file`]), so `smqt sitl` and `smqt fly` accept the same files.
pub fn read_signing_key(path: &std::path::Path) -> Result<[u8; 32], String> {
    crate::link::SigningKey::from_file(path).map(|k| k.to_bytes())
}
