//! One MAVLink 2 endpoint of the SITL on a UDP socket, and optionally a TCP server: parsing
//! every datagram and stream defensively, optional signing, who to answer, and counters of
//! everything refused.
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
//! - **Peers.** Telemetry goes to the fixed targets (if configured: `--target`, and PX4's
//!   per-instance remote port, `--target-base`) and to the last [`MAX_PEERS`] addresses that
//!   sent an accepted frame (a ground station that talks first is answered, as PX4 answers on
//!   its UDP ports).
//! - **TCP** ([`Endpoint::listen_tcp`]): a listening socket, as ArduPilot SITL instance $i$'s
//!   SERIAL0 on 5760 + 10 i. Up to [`MAX_TCP_CLIENTS`] clients at once (one more is refused:
//!   accepted and closed, counted `tcp_refused`); each is a byte stream, reassembled by the
//!   flight link's one framing rule ([`crate::link::split_stream`]: frames split across reads,
//!   garbage skipped, a bounded buffer), then checked as a datagram's frames are; every frame
//!   we send goes to every client too (its bounded send queue: [`crate::link::tcp`]). A client
//!   that closes, errs or stops reading is dropped (counted `tcp_lost`); a new one may connect.
//!
//! Nothing here panics on input: every length comes from the reader, every error is a count.

use std::io;
use std::net::{SocketAddr, TcpListener, UdpSocket};

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkReader, Message};
use mavlink::{SigningConfig, SigningData};

use crate::link::tcp::TcpStreamIo;
use crate::link::StreamBuf;

/// How many learned peers an endpoint answers.
pub const MAX_PEERS: usize = 4;
/// Largest datagram read (bytes): several maximal MAVLink 2 frames.
pub const MAX_DATAGRAM: usize = 4096;
/// Most datagrams drained per [`Endpoint::receive`] call (bounds one poll's work).
pub const MAX_DATAGRAMS_PER_POLL: usize = 256;
/// Most TCP clients served at once per endpoint (a ground station and a second tool, e.g. a
/// log viewer).
pub const MAX_TCP_CLIENTS: usize = 2;
/// Most reads per TCP client per [`Endpoint::receive`] call (bounds one poll's work).
pub const MAX_READS_PER_CLIENT: usize = 16;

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
    /// Send errors (unreachable peer, full buffer, a lost TCP client).
    pub send_errors: u64,
    /// TCP clients accepted.
    pub tcp_accepted: u64,
    /// TCP clients refused (more than [`MAX_TCP_CLIENTS`]).
    pub tcp_refused: u64,
    /// TCP clients lost (closed, a read or write error, not reading).
    pub tcp_lost: u64,
}

/// One TCP client of an endpoint: its connection and its bytes not yet framed.
#[derive(Debug)]
struct TcpClient {
    io: TcpStreamIo,
    buf: StreamBuf,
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
    targets: Vec<SocketAddr>,
    peers: Vec<SocketAddr>,
    tcp: Option<TcpListener>,
    clients: Vec<TcpClient>,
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
            targets: target.into_iter().collect(),
            peers: Vec::with_capacity(MAX_PEERS),
            tcp: None,
            clients: Vec::with_capacity(MAX_TCP_CLIENTS),
            signing,
            counters: Counters::default(),
            buf: vec![0; MAX_DATAGRAM],
        })
    }

    /// Also sends everything to `target` (a fixed destination, e.g. PX4's per-instance remote
    /// port for a ground that listens).
    pub fn add_target(&mut self, target: SocketAddr) {
        if !self.targets.contains(&target) {
            self.targets.push(target);
        }
    }

    /// Listens on TCP `addr` too (port 0: a free port), non-blocking (module doc).
    pub fn listen_tcp(&mut self, addr: SocketAddr) -> io::Result<()> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        self.tcp = Some(listener);
        Ok(())
    }

    /// The bound address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The TCP listening address, when listening.
    pub fn tcp_addr(&self) -> Option<SocketAddr> {
        self.tcp.as_ref().and_then(|l| l.local_addr().ok())
    }

    /// TCP clients connected now.
    pub fn tcp_clients(&self) -> usize {
        self.clients.len()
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
        !self.targets.is_empty() || !self.peers.is_empty() || !self.clients.is_empty()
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
                if let Some(r) = self.accept(&raw, from, true) {
                    out.push(r);
                    accepted += 1;
                }
            }
            if frames == 0 {
                self.counters.malformed += 1;
            }
        }
        self.buf = buf;
        accepted + self.receive_tcp(out)
    }

    /// Accepts new TCP clients and reads every client (bounded), frames into `out`.
    fn receive_tcp(&mut self, out: &mut Vec<Received>) -> usize {
        let Some(listener) = &self.tcp else {
            return 0;
        };
        // a few connections per poll: a flood of connects cannot stall the clock
        for _ in 0..MAX_TCP_CLIENTS + 1 {
            match listener.accept() {
                Ok((stream, _)) if self.clients.len() < MAX_TCP_CLIENTS => {
                    match TcpStreamIo::new(stream) {
                        Ok(io) => {
                            self.counters.tcp_accepted += 1;
                            self.clients.push(TcpClient {
                                io,
                                buf: StreamBuf::default(),
                            });
                        }
                        Err(_) => self.counters.tcp_refused += 1,
                    }
                }
                // over the limit: closed at once (dropped)
                Ok(_) => self.counters.tcp_refused += 1,
                Err(_) => break,
            }
        }
        let mut accepted = 0;
        let mut clients = std::mem::take(&mut self.clients);
        for c in &mut clients {
            let from = c.io.peer();
            for _ in 0..MAX_READS_PER_CLIENT {
                match c.io.recv(c.buf.space()) {
                    Ok(Some(n)) => c.buf.filled(n),
                    Ok(None) | Err(_) => break,
                }
                self.counters.datagrams += 1;
                let mut junk = 0u64;
                let mut got = Vec::new();
                c.buf.split(
                    || junk += 1,
                    |frame| {
                        let mut reader = MavlinkReader::new(frame);
                        match reader.read_any_raw_message::<MavMessage>() {
                            Ok(raw) => {
                                got.push(raw);
                                true
                            }
                            Err(_) => false,
                        }
                    },
                );
                self.counters.malformed += junk;
                for raw in got {
                    if let Some(r) = self.accept(&raw, from, false) {
                        out.push(r);
                        accepted += 1;
                    }
                }
            }
        }
        let before = clients.len();
        clients.retain(|c| c.io.lost().is_none());
        self.counters.tcp_lost += (before - clients.len()) as u64;
        self.clients = clients;
        accepted
    }

    fn accept(
        &mut self,
        raw: &MAVLinkMessageRaw,
        from: SocketAddr,
        learn: bool,
    ) -> Option<Received> {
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
        if learn {
            // a UDP sender is answered at its address; a TCP client is answered on its stream
            self.learn(from);
        }
        Some(Received {
            header,
            message,
            from,
        })
    }

    fn learn(&mut self, from: SocketAddr) {
        if self.targets.contains(&from) {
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
        for dest in self.targets.iter().chain(self.peers.iter()) {
            match self.socket.send_to(bytes, dest) {
                Ok(_) => self.counters.sent += 1,
                Err(_) => self.counters.send_errors += 1,
            }
        }
        for c in &mut self.clients {
            match c.io.send(bytes) {
                Ok(()) => self.counters.sent += 1,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{heartbeat, FrameBuf, Framer};
    use mavlink::MavlinkVersion;
    use std::io::{Read, Write};
    use std::net::TcpStream;
    use std::time::{Duration, Instant};

    /// Receives on `ep` until `n` frames came or 3 s pass (bounded).
    fn receive_until(ep: &mut Endpoint, out: &mut Vec<Received>, n: usize) {
        let end = Instant::now() + Duration::from_secs(3);
        while out.len() < n && Instant::now() < end {
            ep.receive(out);
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The SITL's TCP server (module doc): a frame a client splits across two writes arrives
    /// whole; what the endpoint sends reaches the client (decoded by the mavlink crate's
    /// reader); a client past MAX_TCP_CLIENTS is refused; a client that closes is dropped and
    /// counted, and its place is free again.
    #[test]
    fn tcp_clients_are_served_refused_and_dropped() {
        let mut ep = Endpoint::bind("127.0.0.1:0".parse().unwrap(), 1, 1, None, None).unwrap();
        ep.listen_tcp("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = ep.tcp_addr().unwrap();
        let mut a = TcpStream::connect(addr).unwrap();
        let mut b = TcpStream::connect(addr).unwrap();
        let mut hb = FrameBuf::default();
        Framer::new(245, 191).frame(&heartbeat(), &mut hb);
        let bytes = hb.as_bytes();
        a.write_all(&bytes[..7]).unwrap();
        let mut out = Vec::new();
        ep.receive(&mut out);
        std::thread::sleep(Duration::from_millis(20));
        a.write_all(&bytes[7..]).unwrap();
        receive_until(&mut ep, &mut out, 1);
        assert_eq!(out.len(), 1, "{:?}", ep.counters());
        assert_eq!(out[0].header.system_id, 245);
        assert_eq!(ep.tcp_clients(), 2);
        // a third is accepted by the OS and closed by the endpoint
        let mut c = TcpStream::connect(addr).unwrap();
        c.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        ep.receive(&mut out);
        let end = Instant::now() + Duration::from_secs(2);
        while ep.counters().tcp_refused == 0 && Instant::now() < end {
            ep.receive(&mut out);
        }
        let mut buf = [0u8; 512];
        assert_eq!(c.read(&mut buf).unwrap_or(0), 0, "refused: closed");
        // the endpoint's stream reaches both clients
        ep.send(&MavMessage::HEARTBEAT(heartbeat()));
        for s in [&mut a, &mut b] {
            s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
            let n = s.read(&mut buf).unwrap();
            let mut r = MavlinkReader::new(&buf[..n]);
            let (h, m) = r.read_message::<MavMessage>(MavlinkVersion::V2).unwrap();
            assert_eq!(h.system_id, 1);
            assert!(matches!(m, MavMessage::HEARTBEAT(_)));
        }
        drop(a);
        let end = Instant::now() + Duration::from_secs(2);
        while ep.tcp_clients() == 2 && Instant::now() < end {
            ep.receive(&mut out);
            std::thread::sleep(Duration::from_millis(2));
        }
        let cn = ep.counters();
        assert_eq!((cn.tcp_accepted, cn.tcp_refused, cn.tcp_lost), (2, 1, 1));
        assert_eq!(ep.tcp_clients(), 1);
    }
}
