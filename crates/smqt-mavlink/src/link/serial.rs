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
