//! Transports from one URL setting: `udpout:HOST:PORT` (a known peer),
//! `udpin:HOST:PORT` (bound; locked to the first flight controller heard),
//! `tcpout:HOST:PORT`, `serial:PATH:BAUD`.
//!
//! Unlike the mavlink crate's own `udpin`, which answers whoever sent the
//! latest datagram, a bound socket here never changes peer once locked:
//! a stray sender cannot divert setpoints.

use std::net::SocketAddr;

use tokio::io::{AsyncReadExt, AsyncWriteExt};

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkUrl {
    UdpOut(String),
    UdpIn(String),
    TcpOut(String),
    Serial { path: String, baud: u32 },
}

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("link URL '{0}': expected udpout:HOST:PORT, udpin:HOST:PORT, tcpout:HOST:PORT or serial:PATH:BAUD")]
    BadUrl(String),
    #[error("link I/O: {0}")]
    Io(#[from] std::io::Error),
    #[error("serial: {0}")]
    Serial(#[from] tokio_serial::Error),
    #[error("no peer yet (udpin waits for the flight controller's first heartbeat)")]
    NoPeer,
}

impl std::str::FromStr for LinkUrl {
    type Err = LinkError;
    fn from_str(s: &str) -> Result<Self, LinkError> {
        let bad = || LinkError::BadUrl(s.to_owned());
        let (scheme, rest) = s.split_once(':').ok_or_else(bad)?;
        let host_port = |r: &str| -> Result<String, LinkError> {
            let (h, p) = r.rsplit_once(':').ok_or_else(bad)?;
            if h.is_empty() || p.parse::<u16>().is_err() {
                return Err(bad());
            }
            Ok(r.to_owned())
        };
        match scheme {
            "udpout" | "udp" => Ok(LinkUrl::UdpOut(host_port(rest)?)),
            "udpin" => Ok(LinkUrl::UdpIn(host_port(rest)?)),
            "tcpout" | "tcp" => Ok(LinkUrl::TcpOut(host_port(rest)?)),
            "serial" => {
                let (path, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
                let baud = baud.parse::<u32>().map_err(|_| bad())?;
                if path.is_empty() || baud == 0 {
                    return Err(bad());
                }
                Ok(LinkUrl::Serial {
                    path: path.to_owned(),
                    baud,
                })
            }
            _ => Err(bad()),
        }
    }
}

/// An open transport. Datagram transports report the sender of each read.
#[derive(Debug)]
pub enum Transport {
    Udp {
        socket: tokio::net::UdpSocket,
        /// The one peer we talk to: fixed (udpout) or locked (udpin).
        peer: Option<SocketAddr>,
        lockable: bool,
    },
    Tcp(tokio::net::TcpStream),
    Serial(tokio_serial::SerialStream),
}

impl Transport {
    pub async fn open(url: &LinkUrl) -> Result<Transport, LinkError> {
        Ok(match url {
            LinkUrl::UdpOut(addr) => {
                let peer = tokio::net::lookup_host(addr)
                    .await?
                    .next()
                    .ok_or_else(|| LinkError::BadUrl(addr.clone()))?;
                let local: SocketAddr = if peer.is_ipv4() {
                    ([0, 0, 0, 0], 0).into()
                } else {
                    (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
                };
                Transport::Udp {
                    socket: tokio::net::UdpSocket::bind(local).await?,
                    peer: Some(peer),
                    lockable: false,
                }
            }
            LinkUrl::UdpIn(addr) => Transport::Udp {
                socket: tokio::net::UdpSocket::bind(addr.as_str()).await?,
                peer: None,
                lockable: true,
            },
            LinkUrl::TcpOut(addr) => {
                Transport::Tcp(tokio::net::TcpStream::connect(addr.as_str()).await?)
            }
            LinkUrl::Serial { path, baud } => {
                use tokio_serial::SerialPortBuilderExt as _;
                Transport::Serial(tokio_serial::new(path, *baud).open_native_async()?)
            }
        })
    }

    /// Reads some bytes; for UDP, also whether they came from our peer
    /// (`false`: a stray sender, or no peer locked yet) and the sender.
    pub async fn recv(
        &mut self,
        buf: &mut [u8],
    ) -> Result<(usize, Option<SocketAddr>, bool), LinkError> {
        match self {
            Transport::Udp { socket, peer, .. } => {
                let (n, from) = socket.recv_from(buf).await?;
                Ok((n, Some(from), *peer == Some(from)))
            }
            Transport::Tcp(s) => Ok((s.read(buf).await?, None, true)),
            Transport::Serial(s) => Ok((s.read(buf).await?, None, true)),
        }
    }

    /// Locks a bound UDP socket to `peer` (the flight controller); `true`
    /// when this call locked it.
    pub fn lock_peer(&mut self, from: SocketAddr) -> bool {
        match self {
            Transport::Udp {
                peer: peer @ None,
                lockable: true,
                ..
            } => {
                *peer = Some(from);
                true
            }
            _ => false,
        }
    }

    pub async fn send(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        match self {
            Transport::Udp { socket, peer, .. } => {
                let to = peer.ok_or(LinkError::NoPeer)?;
                socket.send_to(bytes, to).await?;
            }
            Transport::Tcp(s) => s.write_all(bytes).await?,
            Transport::Serial(s) => s.write_all(bytes).await?,
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_parse_or_say_what_is_allowed() {
        assert_eq!(
            "udpout:127.0.0.1:14540".parse::<LinkUrl>().unwrap(),
            LinkUrl::UdpOut("127.0.0.1:14540".into())
        );
        assert_eq!(
            "udpin:0.0.0.0:14540".parse::<LinkUrl>().unwrap(),
            LinkUrl::UdpIn("0.0.0.0:14540".into())
        );
        assert_eq!(
            "serial:/dev/ttyUSB0:57600".parse::<LinkUrl>().unwrap(),
            LinkUrl::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 57600
            }
        );
        for bad in [
            "",
            "udpout:",
            "udpout:host",
            "udpout:host:99999",
            "serial:/dev/x",
            "ftp:a:1",
        ] {
            let e = bad.parse::<LinkUrl>().unwrap_err().to_string();
            assert!(e.contains("expected udpout:HOST:PORT"), "{bad}: {e}");
        }
    }
}
