//! Transports from one URL setting: `udpout:HOST:PORT` (a known peer),
//! `udpin:HOST:PORT` (bound; locked to the first flight controller heard),
//! `tcpout:HOST:PORT`, `serial:PATH:BAUD`.
//!
//! Unlike the mavlink crate's own `udpin`, which answers whoever sent the
//! latest datagram, a bound socket here never changes peer once locked:
//! a stray sender cannot divert setpoints.

use std::net::SocketAddr;

use tokio::io::{AsyncReadExt, AsyncWriteExt};

pub use config::LinkUrl;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{0}")]
    BadUrl(#[from] config::BadLinkUrl),
    #[error("'{0}': no such host")]
    NoHost(String),
    #[error("link I/O: {0}")]
    Io(#[from] std::io::Error),
    #[error("serial: {0}")]
    Serial(#[from] tokio_serial::Error),
    #[error("no peer yet (udpin waits for the flight controller's first heartbeat)")]
    NoPeer,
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
        Transport::open_from(url, None).await
    }

    /// As [`Transport::open`], with `udpout` sending from the local address
    /// `bind` (PX4 SITL's vehicle sends from 14580 to 14540).
    pub async fn open_from(url: &LinkUrl, bind: Option<&str>) -> Result<Transport, LinkError> {
        Ok(match url {
            LinkUrl::UdpOut(addr) => {
                let peer = tokio::net::lookup_host(addr)
                    .await?
                    .next()
                    .ok_or_else(|| LinkError::NoHost(addr.clone()))?;
                let any: SocketAddr = if peer.is_ipv4() {
                    ([0, 0, 0, 0], 0).into()
                } else {
                    (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
                };
                let socket = match bind {
                    Some(b) => tokio::net::UdpSocket::bind(b).await?,
                    None => tokio::net::UdpSocket::bind(any).await?,
                };
                Transport::Udp {
                    socket,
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

    /// The UDP peer talked to, once known.
    pub fn peer(&self) -> Option<SocketAddr> {
        match self {
            Transport::Udp { peer, .. } => *peer,
            _ => None,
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
