//! UDP transports: `udpout://` ([`UdpOut`], send to a configured address) and `udpin://`
//! ([`UdpIn`], listen and answer the first peer). Both sockets are non-blocking.

use std::io;
use std::net::{SocketAddr, UdpSocket};

use super::{PeerRule, Transport};

/// One non-blocking read of `socket`: `Ok(None)` when nothing waits.
fn recv(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<Option<(usize, Option<SocketAddr>)>> {
    match socket.recv_from(buf) {
        Ok((n, from)) => Ok(Some((n, Some(from)))),
        Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
        // ICMP port unreachable on loopback surfaces here: nothing to read
        Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(None),
        Err(e) => Err(e),
    }
}

/// `udpout://`: a non-blocking socket sending to the vehicle's address; the filter takes
/// datagrams from that address only ([`PeerRule::Fixed`]).
#[derive(Debug)]
pub struct UdpOut {
    socket: UdpSocket,
    peer: SocketAddr,
}

impl UdpOut {
    /// Binds `local` (e.g. `127.0.0.1:0`) and sends to `peer`.
    pub fn open(local: SocketAddr, peer: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        socket.set_nonblocking(true)?;
        Ok(Self { socket, peer })
    }

    /// The bound local address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}

impl Transport for UdpOut {
    fn send(&mut self, bytes: &[u8]) -> io::Result<bool> {
        self.socket.send_to(bytes, self.peer).map(|_| true)
    }
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<(usize, Option<SocketAddr>)>> {
        recv(&self.socket, buf)
    }
    fn peer_rule(&self) -> PeerRule {
        PeerRule::Fixed(self.peer)
    }
}

/// `udpin://`: binds the given address and listens. The filter locks in the sender of the first
/// datagram holding an accepted frame ([`PeerRule::LockFirst`]: the configured system id, signed
/// with our key when signing is on) and we send there from then on; before that nothing is sent
/// (`Ok(false)`, counted `no_peer`). The lock holds for the life of the link: a peer that goes
/// silent is not replaced (its heartbeat and attitude stop, so the flight's timeouts abort it),
/// and another sender — a second vehicle on the port, a restarted one on a new source port, a
/// spoofer — is counted `wrong_address` and dropped.
#[derive(Debug)]
pub struct UdpIn {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
}

impl UdpIn {
    /// Binds `local` (e.g. `0.0.0.0:14540`) and waits for a peer.
    pub fn open(local: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        socket.set_nonblocking(true)?;
        Ok(Self { socket, peer: None })
    }

    /// The bound local address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The locked-in peer, once there is one.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }
}

impl Transport for UdpIn {
    fn send(&mut self, bytes: &[u8]) -> io::Result<bool> {
        match self.peer {
            Some(peer) => self.socket.send_to(bytes, peer).map(|_| true),
            None => Ok(false),
        }
    }
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<(usize, Option<SocketAddr>)>> {
        recv(&self.socket, buf)
    }
    fn peer_rule(&self) -> PeerRule {
        match self.peer {
            Some(p) => PeerRule::Fixed(p),
            None => PeerRule::LockFirst,
        }
    }
    fn lock_peer(&mut self, peer: SocketAddr) {
        if self.peer.is_none() {
            self.peer = Some(peer);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FrameBuf, Framer, Link, SigningKey};
    use super::*;
    use mavlink::dialects::common::MavMessage;
    use mavlink::MavlinkVersion;
    use std::time::{Duration, Instant};

    fn heartbeat_from(sysid: u8, key: Option<&SigningKey>) -> Vec<u8> {
        let mut f = Framer::new(sysid, 1);
        if let Some(k) = key {
            f = f.with_signing(k.clone(), 0);
        }
        let mut b = FrameBuf::default();
        f.frame(&super::super::heartbeat(), &mut b);
        b.as_bytes().to_vec()
    }

    fn socket() -> UdpSocket {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        s
    }

    /// Polls `link` until `done` or 2 s pass (bounded).
    fn poll_until(link: &mut Link, mut done: impl FnMut(&Link) -> bool) {
        let end = Instant::now() + Duration::from_secs(2);
        while !done(link) && Instant::now() < end {
            link.poll(16, |_| {});
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// `udpin` (module doc): before a peer nothing is sent (`no_peer`); a sender with the wrong
    /// system id does not lock; the first with the right one does, and is answered (its socket
    /// decodes our heartbeat with the mavlink crate's reader); another address sending the right
    /// system id afterwards is `wrong_address` and gets nothing.
    #[test]
    fn udpin_locks_the_first_peer_with_the_right_system_id() {
        let t = UdpIn::open("127.0.0.1:0".parse().unwrap()).unwrap();
        let here = t.local_addr().unwrap();
        let mut link = Link::new(Box::new(t), Framer::new(245, 191), 1, None);
        link.heartbeat_if_due(0.0);
        assert_eq!((link.counters().no_peer, link.counters().sent), (1, 0));
        let (wrong_sysid, first, second) = (socket(), socket(), socket());
        wrong_sysid.send_to(&heartbeat_from(2, None), here).unwrap();
        poll_until(&mut link, |l| l.counters().foreign_system == 1);
        assert_eq!(link.inbound.peer, None, "a wrong system id must not lock");
        first.send_to(&heartbeat_from(1, None), here).unwrap();
        poll_until(&mut link, |l| l.counters().accepted == 1);
        assert_eq!(link.inbound.peer, Some(first.local_addr().unwrap()));
        assert_eq!(link.locked_peer(), Some(first.local_addr().unwrap()));
        second.send_to(&heartbeat_from(1, None), here).unwrap();
        poll_until(&mut link, |l| l.counters().wrong_address == 1);
        let c = link.counters();
        assert_eq!(
            (c.accepted, c.wrong_address, c.foreign_system),
            (1, 1, 1),
            "{c:?}"
        );
        link.heartbeat_if_due(10.0);
        assert_eq!(link.counters().sent, 1);
        let mut buf = [0u8; 512];
        let (n, from) = first.recv_from(&mut buf).unwrap();
        assert_eq!(from, here);
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        let (h, m) = r.read_message::<MavMessage>(MavlinkVersion::V2).unwrap();
        assert_eq!(h.system_id, 245);
        assert!(matches!(m, MavMessage::HEARTBEAT(_)));
        // the second sender and the wrong one got nothing (200-ms read timeout)
        assert!(second.recv_from(&mut buf).is_err());
        assert!(wrong_sysid.recv_from(&mut buf).is_err());
    }

    /// With signing, only a correctly signed frame locks a `udpin` link: an unsigned one and one
    /// signed with another key from other addresses are dropped (`unsigned`, `bad_signature`)
    /// and leave the link unlocked.
    #[test]
    fn udpin_with_signing_locks_only_a_signed_peer() {
        let key = SigningKey::from_bytes([7; 32]);
        let t = UdpIn::open("127.0.0.1:0".parse().unwrap()).unwrap();
        let here = t.local_addr().unwrap();
        let mut link = Link::new(
            Box::new(t),
            Framer::new(245, 191).with_signing(key.clone(), 0),
            1,
            Some(key.clone()),
        );
        let (unsigned, wrong_key, good) = (socket(), socket(), socket());
        unsigned.send_to(&heartbeat_from(1, None), here).unwrap();
        let other = SigningKey::from_bytes([8; 32]);
        wrong_key
            .send_to(&heartbeat_from(1, Some(&other)), here)
            .unwrap();
        poll_until(&mut link, |l| {
            l.counters().unsigned == 1 && l.counters().bad_signature == 1
        });
        assert_eq!(link.inbound.peer, None);
        good.send_to(&heartbeat_from(1, Some(&key)), here).unwrap();
        poll_until(&mut link, |l| l.counters().accepted == 1);
        assert_eq!(link.inbound.peer, Some(good.local_addr().unwrap()));
        link.heartbeat_if_due(0.0);
        let mut buf = [0u8; 512];
        let (n, _) = good.recv_from(&mut buf).unwrap();
        // our reply is signed with the key: the crate's verifier agrees
        let mut raw = mavlink::MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..n].copy_from_slice(&buf[..n]);
        let data = mavlink::SigningData::from_config(mavlink::SigningConfig::new(
            [7; 32], 0, false, false,
        ));
        assert!(data.verify_signature(&raw));
    }
}
