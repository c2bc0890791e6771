//! The link URLs of a flight file, in the forms MAVSDK and pymavlink users know:
//!
//! | form | does | filter |
//! |---|---|---|
//! | `udpin://IP:PORT` (pymavlink `udpin:IP:PORT`) | binds IP:PORT (`0.0.0.0` for every interface) and listens; answers the first peer | the first datagram with an accepted frame locks its sender in; others `wrong_address` |
//! | `udpout://IP:PORT` (pymavlink `udpout:IP:PORT`) | sends to IP:PORT from an ephemeral port | only IP:PORT (`wrong_address`) |
//! | `udp://IP:PORT` | smqt's older spelling of `udpout://`, kept for existing flight files (MAVSDK 1's `udp://` and pymavlink's `udp:` *listen*: write `udpin://` for that) | as `udpout://` |
//! | `tcp://IP:PORT`, `tcpout://IP:PORT` (MAVSDK 2), pymavlink `tcp:IP:PORT` | connects (within 3 s) to a TCP server: ArduPilot SITL's 5760 + 10·i, mavlink-router's 5760 | the connection's one peer |
//! | `serial:///dev/ttyX:BAUD`, `serial:///dev/ttyX,BAUD`, pymavlink `/dev/ttyX,BAUD` | a serial port, 8N1 | — |
//!
//! Hosts are IP addresses (no name lookup: a flight never waits on DNS). Every form has the
//! same frame checks, signing and counters ([`super`]).

use std::io;
use std::net::SocketAddr;

use super::serial::SerialTransport;
use super::tcp::{TcpTransport, TCP_CONNECT_TIMEOUT};
use super::udp::{UdpIn, UdpOut};
use super::Transport;

/// The forms accepted, for error messages.
pub const ACCEPTED_FORMS: &str =
    "udpin://IP:PORT (listen), udpout://IP:PORT (send to; udp:// is the same), \
     tcp://IP:PORT (connect), serial:///dev/ttyX:BAUD or /dev/ttyX,BAUD";

/// The highest serial baud rate accepted (12 Mbaud: the fastest common USB-serial bridges, e.g.
/// FTDI's high-speed parts; autopilots use 57,600 to 2,000,000).
pub const MAX_BAUD: u32 = 12_000_000;

/// A peer must be one host on a port that can be sent to: not port 0, not the unspecified
/// address, not a broadcast or multicast address.
fn unicast_peer(peer: &SocketAddr) -> Result<(), String> {
    if peer.port() == 0 {
        return Err("port 0 cannot be sent to: give the peer's port (1..=65535)".into());
    }
    let ip = peer.ip();
    if ip.is_unspecified() {
        return Err(format!(
            "{ip} is the unspecified address, not a host: give the peer's address"
        ));
    }
    listenable(peer)
}

/// A listening address must be one this host can bind for one peer: not a broadcast or
/// multicast address (the unspecified `0.0.0.0` / `::` is every interface, accepted).
fn listenable(addr: &SocketAddr) -> Result<(), String> {
    let ip = addr.ip();
    if ip.is_multicast() {
        return Err(format!(
            "{ip} is a multicast address: give one host's address"
        ));
    }
    if let std::net::IpAddr::V4(v4) = ip {
        if v4.is_broadcast() {
            return Err(format!(
                "{ip} is the broadcast address (sends are refused without SO_BROADCAST): give one host's address"
            ));
        }
    }
    Ok(())
}

/// Where a link goes, parsed from a flight file's URL (module doc).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// `udpout://HOST:PORT` (or `udp://`): the peer's address; we bind `local` (an ephemeral
    /// port on the same address family, loopback for a loopback peer).
    UdpOut {
        /// The peer.
        peer: SocketAddr,
        /// Our socket.
        local: SocketAddr,
    },
    /// `udpin://HOST:PORT`: we bind `local` and answer the first peer.
    UdpIn {
        /// Our socket.
        local: SocketAddr,
    },
    /// `tcp://HOST:PORT`: a client connection.
    Tcp {
        /// The server.
        peer: SocketAddr,
    },
    /// `serial:///dev/ttyX:BAUD`.
    Serial {
        /// Device path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
}

/// `rest` as IP:PORT, else the error with the form's example.
fn socket_addr(url: &str, rest: &str, form: &str, example: &str) -> Result<SocketAddr, String> {
    rest.parse().map_err(|_| {
        format!(
            "`{url}`: expected {form}: an IP address (no host names) and a port, e.g. {example}"
        )
    })
}

impl Endpoint {
    /// Parses a link URL (module doc). Refused: a port 0 (nothing listens there, or nobody
    /// knows where we listen), a peer that is not one host (unspecified `0.0.0.0` / `::`, the
    /// broadcast `255.255.255.255`, multicast), a listening address that is broadcast or
    /// multicast, a serial baud rate of 0 or above [`MAX_BAUD`], an empty device path; every
    /// other text with the list of accepted forms ([`ACCEPTED_FORMS`]).
    pub fn parse(url: &str) -> Result<Self, String> {
        let scheme = |names: &[&str]| {
            names.iter().find_map(|n| {
                url.strip_prefix(&format!("{n}://"))
                    .or_else(|| url.strip_prefix(&format!("{n}:")))
            })
        };
        if let Some(rest) = scheme(&["udpin"]) {
            let local = socket_addr(url, rest, "udpin://IP:PORT", "udpin://0.0.0.0:14540")?;
            if local.port() == 0 {
                return Err(format!(
                    "`{url}`: port 0 would listen on a port no vehicle knows: give the port it sends to (1..=65535)"
                ));
            }
            listenable(&local).map_err(|why| format!("`{url}`: {why}"))?;
            return Ok(Endpoint::UdpIn { local });
        }
        if let Some(rest) = url.strip_prefix("udp://").or_else(|| scheme(&["udpout"])) {
            let peer = socket_addr(url, rest, "udpout://IP:PORT", "udpout://127.0.0.1:14580")?;
            unicast_peer(&peer).map_err(|why| format!("`{url}`: {why}"))?;
            let local = if peer.ip().is_loopback() {
                SocketAddr::new(peer.ip(), 0)
            } else if peer.is_ipv4() {
                SocketAddr::from(([0, 0, 0, 0], 0))
            } else {
                SocketAddr::from(([0u16; 8], 0))
            };
            return Ok(Endpoint::UdpOut { peer, local });
        }
        if let Some(rest) = scheme(&["tcpout", "tcp"]) {
            let peer = socket_addr(url, rest, "tcp://IP:PORT", "tcp://127.0.0.1:5760")?;
            unicast_peer(&peer).map_err(|why| format!("`{url}`: {why}"))?;
            return Ok(Endpoint::Tcp { peer });
        }
        let serial = url
            .strip_prefix("serial://")
            .or_else(|| url.starts_with('/').then_some(url));
        if let Some(rest) = serial {
            let form = "serial:///dev/ttyX:BAUD or /dev/ttyX,BAUD";
            let (path, baud) = rest
                .rsplit_once(',')
                .or_else(|| rest.rsplit_once(':'))
                .ok_or_else(|| format!("`{url}`: expected {form} (no baud rate)"))?;
            if path.is_empty() {
                return Err(format!("`{url}`: no device path ({form})"));
            }
            let baud: u32 = baud
                .parse()
                .map_err(|_| format!("`{url}`: `{baud}` is not a baud rate ({form})"))?;
            if baud == 0 || baud > MAX_BAUD {
                return Err(format!(
                    "`{url}`: baud rate {baud} must be in 1..={MAX_BAUD} (e.g. 57600, 115200, 921600)"
                ));
            }
            return Ok(Endpoint::Serial {
                path: path.to_owned(),
                baud,
            });
        }
        let hint = if url.starts_with("udp:") {
            " (pymavlink's `udp:` listens: write udpin://IP:PORT for that, udpout://IP:PORT to send)"
        } else {
            ""
        };
        Err(format!(
            "`{url}`: unknown link{hint}; accepted: {ACCEPTED_FORMS}"
        ))
    }

    /// Opens the transport (TCP: connects, within [`TCP_CONNECT_TIMEOUT`]).
    pub fn open(&self) -> io::Result<Box<dyn Transport>> {
        Ok(match self {
            Endpoint::UdpOut { peer, local } => Box::new(UdpOut::open(*local, *peer)?),
            Endpoint::UdpIn { local } => Box::new(UdpIn::open(*local)?),
            Endpoint::Tcp { peer } => Box::new(TcpTransport::connect(*peer, TCP_CONNECT_TIMEOUT)?),
            Endpoint::Serial { path, baud } => Box::new(SerialTransport::open(path, *baud)?),
        })
    }

    /// The address this endpoint binds for listening (`udpin`), if any: two links cannot share
    /// one.
    pub fn listen_addr(&self) -> Option<SocketAddr> {
        match self {
            Endpoint::UdpIn { local } => Some(*local),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every accepted form parses to its endpoint (the module doc's table).
    #[test]
    fn every_form_parses() {
        let a = |s: &str| -> SocketAddr { s.parse().unwrap() };
        let cases = [
            (
                "udpin://0.0.0.0:14540",
                Endpoint::UdpIn {
                    local: a("0.0.0.0:14540"),
                },
            ),
            (
                "udpin:127.0.0.1:14550",
                Endpoint::UdpIn {
                    local: a("127.0.0.1:14550"),
                },
            ),
            (
                "udpout://127.0.0.1:14580",
                Endpoint::UdpOut {
                    peer: a("127.0.0.1:14580"),
                    local: a("127.0.0.1:0"),
                },
            ),
            (
                "udp://127.0.0.1:14580",
                Endpoint::UdpOut {
                    peer: a("127.0.0.1:14580"),
                    local: a("127.0.0.1:0"),
                },
            ),
            (
                "udpout:10.0.0.2:14550",
                Endpoint::UdpOut {
                    peer: a("10.0.0.2:14550"),
                    local: a("0.0.0.0:0"),
                },
            ),
            (
                "tcp://127.0.0.1:5760",
                Endpoint::Tcp {
                    peer: a("127.0.0.1:5760"),
                },
            ),
            (
                "tcpout://127.0.0.1:5770",
                Endpoint::Tcp {
                    peer: a("127.0.0.1:5770"),
                },
            ),
            (
                "tcp:[::1]:5760",
                Endpoint::Tcp {
                    peer: a("[::1]:5760"),
                },
            ),
            (
                "serial:///dev/ttyUSB0:921600",
                Endpoint::Serial {
                    path: "/dev/ttyUSB0".into(),
                    baud: 921_600,
                },
            ),
            (
                "serial:///dev/ttyACM0,57600",
                Endpoint::Serial {
                    path: "/dev/ttyACM0".into(),
                    baud: 57_600,
                },
            ),
            (
                "/dev/ttyUSB0,921600",
                Endpoint::Serial {
                    path: "/dev/ttyUSB0".into(),
                    baud: 921_600,
                },
            ),
        ];
        for (url, want) in cases {
            assert_eq!(Endpoint::parse(url), Ok(want), "{url}");
        }
    }

    /// Every refused form says why, and an unknown one lists the accepted forms.
    #[test]
    fn refused_forms_say_why() {
        let cases = [
            ("tcp://x", "tcp://IP:PORT"),
            ("tcp://localhost:5760", "no host names"),
            ("tcp://127.0.0.1:0", "port 0"),
            ("tcp://0.0.0.0:5760", "unspecified"),
            ("udpin://127.0.0.1:0", "port 0"),
            ("udpin://239.0.0.1:14550", "multicast"),
            ("udpin://255.255.255.255:14550", "broadcast"),
            ("udpout://0.0.0.0:14550", "unspecified"),
            ("udp://nowhere", "udpout://IP:PORT"),
            ("udp:127.0.0.1:14550", "udpin://"),
            ("serial:///dev/ttyUSB0", "no baud"),
            ("/dev/ttyUSB0,0", "baud rate 0"),
            ("http://x", "accepted: udpin://"),
            ("", "accepted: udpin://"),
        ];
        for (url, words) in cases {
            let e = Endpoint::parse(url).unwrap_err();
            assert!(e.contains(words), "{url}: `{words}` not in {e}");
        }
    }
}
