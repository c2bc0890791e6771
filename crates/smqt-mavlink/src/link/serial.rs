//! `serial://`: a serial port as a byte stream (frames may be split across reads: the link
//! reassembles them, [`super::StreamBuf`]).

use std::io::{self, Read, Write};
use std::net::SocketAddr;
use std::time::Duration;

use super::{Framing, PeerRule, Transport};

/// A serial port (8N1, no flow control), read with a 1-ms timeout.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
}

impl core::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "SerialTransport({:?})", self.port.name())
    }
}

impl SerialTransport {
    /// Wraps a port already open (e.g. one end of a pseudo-terminal pair); reads should time out
    /// within a millisecond, as [`SerialTransport::open`]'s do.
    pub fn from_port(port: Box<dyn serialport::SerialPort>) -> Self {
        Self { port }
    }

    /// Opens `path` at `baud`.
    pub fn open(path: &str, baud: u32) -> io::Result<Self> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(1))
            .open()
            .map_err(io::Error::other)?;
        Ok(Self { port })
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<bool> {
        self.port.write_all(bytes).map(|()| true)
    }
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<(usize, Option<SocketAddr>)>> {
        match self.port.read(buf) {
            Ok(0) => Ok(None),
            Ok(n) => Ok(Some((n, None))),
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(None),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e),
        }
    }
    fn peer_rule(&self) -> PeerRule {
        PeerRule::Any
    }
    fn framing(&self) -> Framing {
        Framing::Stream
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FrameBuf, Framer, Link};
    use super::*;
    use mavlink::dialects::common::MavMessage;
    use mavlink::MavlinkVersion;
    use serialport::SerialPort;
    use std::time::Instant;

    /// A serial link reads a byte stream: a frame written in two pieces 20 ms apart (two reads
    /// of the port, which used to be checked apart and lost as `malformed` halves: 3 counted,
    /// none accepted, when the link is switched back to datagram framing) arrives whole, and
    /// our heartbeat comes out whole at the other end (decoded by the mavlink crate's reader).
    /// A pseudo-terminal pair stands in for the cable.
    #[test]
    fn a_frame_split_across_serial_reads_arrives_whole() {
        let (mut master, mut slave) = serialport::TTYPort::pair().unwrap();
        slave.set_timeout(Duration::from_millis(1)).unwrap();
        master.set_timeout(Duration::from_millis(500)).unwrap();
        let t = SerialTransport::from_port(Box::new(slave));
        let mut link = Link::new(Box::new(t), Framer::new(245, 191), 1, None);
        let mut b = FrameBuf::default();
        Framer::new(1, 1).frame(&super::super::heartbeat(), &mut b);
        let bytes = b.as_bytes();
        master.write_all(&bytes[..5]).unwrap();
        master.flush().unwrap();
        let mut n = 0;
        let end = Instant::now() + Duration::from_millis(20);
        while Instant::now() < end {
            link.poll(4, |_| n += 1);
        }
        master.write_all(&bytes[5..]).unwrap();
        master.flush().unwrap();
        let end = Instant::now() + Duration::from_secs(2);
        while n == 0 && Instant::now() < end {
            link.poll(4, |_| n += 1);
        }
        let c = link.counters();
        assert_eq!((n, c.accepted, c.malformed), (1, 1, 0), "{c:?}");
        assert!(
            c.datagrams >= 2,
            "read in one piece: the test did not split it ({c:?})"
        );
        link.heartbeat_if_due(0.0);
        let mut got = Vec::new();
        let mut buf = [0u8; 256];
        let end = Instant::now() + Duration::from_secs(2);
        while got.len() < bytes.len() && Instant::now() < end {
            if let Ok(k) = master.read(&mut buf) {
                got.extend_from_slice(&buf[..k]);
            }
        }
        let mut r = mavlink::MavlinkReader::new(got.as_slice());
        let (h, m) = r.read_message::<MavMessage>(MavlinkVersion::V2).unwrap();
        assert_eq!(h.system_id, 245);
        assert!(matches!(m, MavMessage::HEARTBEAT(_)));
    }
}
