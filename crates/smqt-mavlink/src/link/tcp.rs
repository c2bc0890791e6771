//! `tcp://`: a MAVLink byte stream over a TCP connection — SITL's serial 0 (ArduPilot SITL
//! instance $i$ listens on 5760 + 10 i), mavlink-router's TCP server (5760).
//!
//! [`TcpStreamIo`] is one non-blocking connection with a bounded send queue, shared by the
//! flight's client ([`TcpTransport`]) and the SITL's server (`sitl::endpoint`):
//! - **Connect** ([`TcpTransport::connect`]): once, within [`TCP_CONNECT_TIMEOUT`]; `TCP_NODELAY`
//!   on (a 100-Hz setpoint must not wait for Nagle's coalescing).
//! - **Send**: a frame is written at once when the socket takes it; what it does not take (a
//!   partial write, a full socket buffer) waits in a queue of at most [`TCP_QUEUE_MAX`] bytes,
//!   written before anything newer, so frames are never interleaved or cut. A queue that would
//!   overflow means the peer has read nothing for a long time: the connection is declared lost.
//! - **Lost**: the peer closing (a read of 0 bytes), a read or write error, or the queue
//!   overflowing ends the connection for good ([`TcpStreamIo::lost`] says why); every later
//!   send fails with that reason. There is no reconnection: a flight whose vehicle link is lost
//!   aborts on its link timeout, and the vehicle's own failsafe (PX4 `COM_OF_LOSS_T`, ArduPilot's
//!   GUIDED timeout) lands it, since our LAND can no longer reach it.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use super::{Framing, PeerRule, Transport};

/// The longest wait for a TCP connection to open (s): a SITL or router on the same network
/// answers within milliseconds; past it, `smqt fly` stops before any flight.
pub const TCP_CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// The largest send queue of a TCP connection (bytes): 16 KiB holds about 2.5 s of one vehicle's
/// stream (100 Hz × a 64-byte signed `SET_ATTITUDE_TARGET`), past the flight's default link
/// timeout (0.5 s): only a peer that stopped reading fills it.
pub const TCP_QUEUE_MAX: usize = 16 * 1024;

/// One non-blocking TCP connection carrying a byte stream (module doc).
#[derive(Debug)]
pub struct TcpStreamIo {
    stream: TcpStream,
    peer: SocketAddr,
    queue: Vec<u8>,
    lost: Option<String>,
}

impl TcpStreamIo {
    /// Wraps a connected stream: non-blocking, `TCP_NODELAY`.
    pub fn new(stream: TcpStream) -> io::Result<Self> {
        stream.set_nonblocking(true)?;
        stream.set_nodelay(true)?;
        let peer = stream.peer_addr()?;
        Ok(Self {
            stream,
            peer,
            // allocated once: the queue never grows past it (send refuses)
            queue: Vec::with_capacity(TCP_QUEUE_MAX),
            lost: None,
        })
    }

    /// The peer's address.
    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    /// Why the connection is gone, once it is.
    pub fn lost(&self) -> Option<&str> {
        self.lost.as_deref()
    }

    fn lose(&mut self, why: String) -> io::Error {
        let e = io::Error::new(
            io::ErrorKind::NotConnected,
            format!("connection lost: {why}"),
        );
        if self.lost.is_none() {
            self.lost = Some(why);
            let _ = self.stream.shutdown(std::net::Shutdown::Both);
        }
        e
    }

    fn lost_error(&self) -> Option<io::Error> {
        self.lost.as_ref().map(|why| {
            io::Error::new(
                io::ErrorKind::NotConnected,
                format!("connection lost: {why} (not reconnected)"),
            )
        })
    }

    /// Writes what the queue holds, as far as the socket takes it.
    pub fn flush(&mut self) -> io::Result<()> {
        if let Some(e) = self.lost_error() {
            return Err(e);
        }
        while !self.queue.is_empty() {
            match self.stream.write(&self.queue) {
                Ok(0) => return Err(self.lose("the peer takes no more bytes".into())),
                Ok(n) => {
                    self.queue.drain(..n);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.lose(format!("write: {e}"))),
            }
        }
        Ok(())
    }

    /// Sends `bytes` whole, in order after anything queued (module doc).
    pub fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.flush()?;
        let mut rest = bytes;
        if self.queue.is_empty() {
            while !rest.is_empty() {
                match self.stream.write(rest) {
                    Ok(0) => return Err(self.lose("the peer takes no more bytes".into())),
                    Ok(n) => rest = rest.get(n..).unwrap_or(&[]),
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(self.lose(format!("write: {e}"))),
                }
            }
        }
        if rest.is_empty() {
            return Ok(());
        }
        if self.queue.len() + rest.len() > TCP_QUEUE_MAX {
            return Err(self.lose(format!(
                "the peer has not read {} queued bytes (send queue full)",
                self.queue.len()
            )));
        }
        self.queue.extend_from_slice(rest);
        Ok(())
    }

    /// Reads what is there: `Ok(None)` when nothing waits; the peer closing or a read error
    /// loses the connection (an `Err` with the reason).
    pub fn recv(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        if let Some(e) = self.lost_error() {
            return Err(e);
        }
        // queued bytes go out even when nothing new is sent
        let _ = self.flush();
        if buf.is_empty() {
            return Ok(None);
        }
        loop {
            return match self.stream.read(buf) {
                Ok(0) => Err(self.lose("closed by the peer".into())),
                Ok(n) => Ok(Some(n)),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => Err(self.lose(format!("read: {e}"))),
            };
        }
    }
}

/// `tcp://`: a client connection to a vehicle, a SITL or a router (module doc). A connected
/// stream has one peer, so the address check does not apply ([`PeerRule::Any`]); the system
/// id, CRC and signature checks do.
#[derive(Debug)]
pub struct TcpTransport {
    io: TcpStreamIo,
}

impl TcpTransport {
    /// Connects to `peer` within `timeout`.
    pub fn connect(peer: SocketAddr, timeout: Duration) -> io::Result<Self> {
        let stream = TcpStream::connect_timeout(&peer, timeout).map_err(|e| {
            io::Error::new(
                e.kind(),
                format!("cannot connect within {} s: {e}", timeout.as_secs_f64()),
            )
        })?;
        Ok(Self {
            io: TcpStreamIo::new(stream)?,
        })
    }
}

impl Transport for TcpTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<bool> {
        self.io.send(bytes).map(|()| true)
    }
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<(usize, Option<SocketAddr>)>> {
        let peer = self.io.peer();
        self.io.recv(buf).map(|r| r.map(|n| (n, Some(peer))))
    }
    fn peer_rule(&self) -> PeerRule {
        PeerRule::Any
    }
    fn framing(&self) -> Framing {
        Framing::Stream
    }
    fn lost(&self) -> Option<&str> {
        self.io.lost()
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FrameBuf, Framer, Link, SigningKey};
    use super::*;
    use mavlink::dialects::common::{MavMessage, ATTITUDE_QUATERNION_DATA};
    use mavlink::MavlinkVersion;
    use std::net::TcpListener;
    use std::time::Instant;

    fn attitude(sysid: u8, key: Option<&SigningKey>, t_ms: u32) -> Vec<u8> {
        let mut f = Framer::new(sysid, 1);
        if let Some(k) = key {
            f = f.with_signing(k.clone(), 0);
        }
        let mut b = FrameBuf::default();
        f.frame(
            &ATTITUDE_QUATERNION_DATA {
                time_boot_ms: t_ms,
                q1: 1.0,
                ..Default::default()
            },
            &mut b,
        );
        b.as_bytes().to_vec()
    }

    /// A test server: accepts one client, writes `script` (each piece then a 20-ms pause, so
    /// the client reads them apart), reads what the client sent for 100 ms, then closes.
    /// Returns the address and the bytes it read.
    fn server(script: Vec<Vec<u8>>) -> (SocketAddr, std::thread::JoinHandle<Vec<u8>>) {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        let h = std::thread::spawn(move || {
            let (mut s, _) = l.accept().unwrap();
            s.set_nodelay(true).unwrap();
            for piece in script {
                s.write_all(&piece).unwrap();
                s.flush().unwrap();
                std::thread::sleep(Duration::from_millis(20));
            }
            s.set_read_timeout(Some(Duration::from_millis(100)))
                .unwrap();
            let mut got = Vec::new();
            let mut buf = [0u8; 1024];
            while let Ok(n) = s.read(&mut buf) {
                if n == 0 {
                    break;
                }
                got.extend_from_slice(&buf[..n]);
            }
            got
        });
        (addr, h)
    }

    /// Polls `link` until `done` or 3 s pass (bounded).
    fn poll_until(link: &mut Link, n: &mut usize, mut done: impl FnMut(&Link, usize) -> bool) {
        let end = Instant::now() + Duration::from_secs(3);
        while !done(link, *n) && Instant::now() < end {
            link.poll(16, |_| *n += 1);
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// `tcp://` against a server that splits a frame across three writes, sends garbage
    /// between frames and a frame of another system, then closes: the two frames of the right
    /// system arrive whole (a frame cut by reads is put back together), the garbage is counted
    /// `malformed`, the foreign one `foreign_system`; our heartbeat reaches the server whole
    /// (the mavlink crate's reader decodes it); the close is the link's loss, and every later
    /// send fails with it.
    #[test]
    fn tcp_reassembles_split_frames_skips_garbage_and_reports_the_close() {
        let a = attitude(1, None, 10);
        let b = attitude(1, None, 20);
        let script = vec![
            a[..3].to_vec(),
            a[3..20].to_vec(),
            a[20..].to_vec(),
            vec![0x00, 0xFD, 0x07, 0x99, 0x13],
            attitude(2, None, 15),
            b.clone(),
        ];
        let (addr, h) = server(script);
        let t = TcpTransport::connect(addr, TCP_CONNECT_TIMEOUT).unwrap();
        let mut link = Link::new(Box::new(t), Framer::new(245, 191), 1, None);
        link.heartbeat_if_due(0.0);
        let mut n = 0usize;
        poll_until(&mut link, &mut n, |l, _| l.lost().is_some());
        let c = link.counters();
        assert_eq!(n, 2, "{c:?}");
        assert_eq!((c.accepted, c.foreign_system), (2, 1), "{c:?}");
        assert!(c.malformed >= 1, "{c:?}");
        assert!(link.lost().unwrap().contains("closed by the peer"));
        let got = h.join().unwrap();
        let mut r = mavlink::MavlinkReader::new(got.as_slice());
        let (hd, m) = r.read_message::<MavMessage>(MavlinkVersion::V2).unwrap();
        assert_eq!(hd.system_id, 245);
        assert!(matches!(m, MavMessage::HEARTBEAT(_)));
        link.heartbeat_if_due(10.0);
        assert_eq!(link.counters().send_errors, 1);
        assert!(
            link.last_send_error()
                .is_some_and(|e| e.contains("connection lost")),
            "{:?}",
            link.last_send_error()
        );
    }

    /// Signing over TCP: a signed frame split across writes is verified once whole; one signed
    /// with another key and an unsigned one are dropped (`bad_signature`, `unsigned`).
    #[test]
    fn tcp_with_signing_checks_split_signed_frames() {
        let key = SigningKey::from_bytes([9; 32]);
        let good = attitude(1, Some(&key), 10);
        let other = SigningKey::from_bytes([1; 32]);
        let script = vec![
            good[..good.len() - 5].to_vec(),
            good[good.len() - 5..].to_vec(),
            attitude(1, Some(&other), 11),
            attitude(1, None, 12),
        ];
        let (addr, h) = server(script);
        let t = TcpTransport::connect(addr, TCP_CONNECT_TIMEOUT).unwrap();
        let mut link = Link::new(
            Box::new(t),
            Framer::new(245, 191).with_signing(key.clone(), 0),
            1,
            Some(key),
        );
        let mut n = 0usize;
        poll_until(&mut link, &mut n, |l, _| l.lost().is_some());
        let c = link.counters();
        assert_eq!(
            (n as u64, c.accepted, c.bad_signature, c.unsigned),
            (1, 1, 1, 1),
            "{c:?}"
        );
        h.join().unwrap();
    }

    /// Nothing listening: the connection is refused at once (well within the timeout), with
    /// the address's words.
    #[test]
    fn tcp_connect_to_nothing_fails_in_bounded_time() {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        drop(l);
        let t0 = Instant::now();
        let e = TcpTransport::connect(addr, TCP_CONNECT_TIMEOUT).unwrap_err();
        assert!(t0.elapsed() <= TCP_CONNECT_TIMEOUT + Duration::from_millis(500));
        assert!(e.to_string().contains("cannot connect"), "{e}");
    }

    /// A peer that never reads: sends queue up to TCP_QUEUE_MAX, then the connection is lost
    /// ("send queue full"), not blocked on and not grown.
    #[test]
    fn a_peer_that_never_reads_fills_the_bounded_queue_and_is_lost() {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        let stream = TcpStream::connect(addr).unwrap();
        let (_held, _) = l.accept().unwrap();
        let mut io = TcpStreamIo::new(stream).unwrap();
        let frame = attitude(1, None, 1);
        let mut result = Ok(());
        // the kernel's socket buffers take some MB (Linux: tcp_wmem + tcp_rmem maxima, 4 + 6 MB
        // by default); 10^6 frames of 44 B = 44 MB is well past them
        for _ in 0..1_000_000 {
            result = io.send(&frame);
            if result.is_err() {
                break;
            }
        }
        let e = result.unwrap_err();
        assert!(e.to_string().contains("send queue full"), "{e}");
        assert!(io.queue.len() <= TCP_QUEUE_MAX);
        assert!(io.queue.capacity() <= TCP_QUEUE_MAX);
    }
}
