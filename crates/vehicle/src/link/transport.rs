//! Bytes in and out: UDP datagrams, a TCP stream or a serial port. Frames are found and CRC-checked
//! by `mavlink`'s own reader (garbage and broken frames are skipped there); decoding and every
//! decision about them is the link's.
//!
//! UDP is read one datagram at a time so that each frame is known with the address it came from: a
//! listening link replies to the vehicle it locked onto, not to whoever spoke last.

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::Mutex;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MAVLinkMessageRaw, MavlinkReader};

use super::address::LinkAddress;

/// How long a read blocks before the receiving thread looks up (to notice a shutdown).
pub(crate) const READ_POLL: Duration = Duration::from_millis(100);

/// One CRC-valid frame and, on UDP, where it came from.
pub(crate) struct Frame {
    pub raw: MAVLinkMessageRaw,
    pub from: Option<SocketAddr>,
}

type ByteStream = Box<dyn Read + Send>;

pub(crate) enum Reader {
    Udp {
        socket: UdpSocket,
        buffer: Vec<u8>,
        pending: VecDeque<Frame>,
    },
    Stream(MavlinkReader<ByteStream>),
    /// `tcpin:` before its client connects.
    Listening(TcpListener),
}

pub(crate) enum Writer {
    Udp {
        socket: UdpSocket,
        /// `udpin:` learns it from the vehicle; `udpout:` has it from the start.
        peer: Mutex<Option<SocketAddr>>,
        fixed_peer: bool,
    },
    Stream(Mutex<Option<Box<dyn Write + Send>>>),
}

/// What the reader has for the caller. A frame is moved once, some 30 times a second: not worth
/// a box.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Read1 {
    Frame(Frame),
    /// Nothing within [`READ_POLL`].
    Idle,
    /// `tcpin:` accepted its client; the writer needs this half of its stream.
    Accepted(Box<dyn Write + Send>),
}

pub(crate) fn resolve(host: &str, port: u16) -> io::Result<SocketAddr> {
    let host = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
    (host, port)
        .to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, format!("{host} resolves to no address")))
}

/// Opens the transport; returns its reader, writer and the locally bound address (for `udpin:` and
/// `tcpin:` on port 0, the port the OS chose).
pub(crate) fn open(
    address: &LinkAddress,
    connect_timeout: Duration,
) -> io::Result<(Reader, Writer, Option<SocketAddr>)> {
    let udp = |socket: UdpSocket,
               peer: Option<SocketAddr>|
     -> io::Result<(Reader, Writer, Option<SocketAddr>)> {
        socket.set_read_timeout(Some(READ_POLL))?;
        let local = socket.local_addr().ok();
        let reader =
            Reader::Udp { socket: socket.try_clone()?, buffer: vec![0; 65_536], pending: VecDeque::new() };
        let writer = Writer::Udp { socket, fixed_peer: peer.is_some(), peer: Mutex::new(peer) };
        Ok((reader, writer, local))
    };
    match address {
        LinkAddress::UdpIn { host, port } => udp(UdpSocket::bind(resolve(host, *port)?)?, None),
        LinkAddress::UdpOut { host, port } => {
            let peer = resolve(host, *port)?;
            let any: SocketAddr =
                if peer.is_ipv4() { ([0, 0, 0, 0], 0).into() } else { ([0u16; 8], 0).into() };
            udp(UdpSocket::bind(any)?, Some(peer))
        }
        LinkAddress::TcpIn { host, port } => {
            let listener = TcpListener::bind(resolve(host, *port)?)?;
            listener.set_nonblocking(true)?;
            let local = listener.local_addr().ok();
            Ok((Reader::Listening(listener), Writer::Stream(Mutex::new(None)), local))
        }
        LinkAddress::TcpOut { host, port } => {
            let stream = TcpStream::connect_timeout(&resolve(host, *port)?, connect_timeout)?;
            let (reader, writer) = stream_pair(stream)?;
            Ok((reader, Writer::Stream(Mutex::new(Some(writer))), None))
        }
        LinkAddress::Serial { device, baud } => {
            let port = serialport::new(device, *baud).timeout(READ_POLL).open().map_err(io::Error::from)?;
            let writer = port.try_clone().map_err(io::Error::from)?;
            let reader: ByteStream = Box::new(port);
            Ok((
                Reader::Stream(MavlinkReader::new(reader)),
                Writer::Stream(Mutex::new(Some(Box::new(writer)))),
                None,
            ))
        }
    }
}

fn stream_pair(stream: TcpStream) -> io::Result<(Reader, Box<dyn Write + Send>)> {
    stream.set_nodelay(true)?;
    stream.set_read_timeout(Some(READ_POLL))?;
    let writer = stream.try_clone()?;
    let reader: ByteStream = Box::new(stream);
    Ok((Reader::Stream(MavlinkReader::new(reader)), Box::new(writer)))
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted)
}

impl Reader {
    /// The next frame, [`Read1::Idle`] after [`READ_POLL`] without one, or the error that ended the
    /// transport (a closed TCP connection, an unplugged serial port).
    pub(crate) fn next(&mut self) -> io::Result<Read1> {
        match self {
            Reader::Udp { socket, buffer, pending } => {
                if let Some(frame) = pending.pop_front() {
                    return Ok(Read1::Frame(frame));
                }
                let (n, from) = match socket.recv_from(buffer) {
                    Ok(got) => got,
                    Err(e) if is_timeout(&e) => return Ok(Read1::Idle),
                    // A previous send to a closed port comes back as ECONNREFUSED on Linux; it says
                    // nothing about what we read, so wait for the next datagram.
                    Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => return Ok(Read1::Idle),
                    Err(e) => return Err(e),
                };
                let mut frames = MavlinkReader::new(&buffer[..n]);
                // The datagram ends in EOF; a frame cut short by it is simply not returned.
                while let Ok(raw) = frames.read_any_raw_message::<MavMessage>() {
                    pending.push_back(Frame { raw, from: Some(from) });
                }
                Ok(pending.pop_front().map_or(Read1::Idle, Read1::Frame))
            }
            Reader::Stream(reader) => match reader.read_any_raw_message::<MavMessage>() {
                Ok(raw) => Ok(Read1::Frame(Frame { raw, from: None })),
                Err(mavlink::error::MessageReadError::Io(e)) if is_timeout(&e) => Ok(Read1::Idle),
                Err(mavlink::error::MessageReadError::Io(e)) => Err(e),
                Err(e) => Err(io::Error::new(io::ErrorKind::InvalidData, e.to_string())),
            },
            Reader::Listening(listener) => match listener.accept() {
                Ok((stream, _)) => {
                    stream.set_nonblocking(false)?;
                    let (reader, writer) = stream_pair(stream)?;
                    *self = reader;
                    Ok(Read1::Accepted(writer))
                }
                Err(e) if is_timeout(&e) => {
                    std::thread::sleep(READ_POLL);
                    Ok(Read1::Idle)
                }
                Err(e) => Err(e),
            },
        }
    }
}

impl Writer {
    /// Sends one frame's bytes. `Ok(false)`: nowhere to send yet (a listening link before anyone
    /// spoke to it).
    pub(crate) fn send(&self, bytes: &[u8]) -> io::Result<bool> {
        match self {
            Writer::Udp { socket, peer, .. } => {
                let to = *peer.lock().map_err(|_| poisoned())?;
                match to {
                    Some(to) => socket.send_to(bytes, to).map(|_| true),
                    None => Ok(false),
                }
            }
            Writer::Stream(stream) => match stream.lock().map_err(|_| poisoned())?.as_mut() {
                Some(stream) => stream.write_all(bytes).map(|_| true),
                None => Ok(false),
            },
        }
    }

    /// Points a listening UDP link at `to`; a no-op for `udpout:` and streams.
    pub(crate) fn reply_to(&self, to: SocketAddr) {
        if let Writer::Udp { peer, fixed_peer: false, .. } = self
            && let Ok(mut peer) = peer.lock()
        {
            *peer = Some(to);
        }
    }

    /// Gives a `tcpin:` writer the stream its listener accepted.
    pub(crate) fn attach(&self, stream: Box<dyn Write + Send>) -> io::Result<()> {
        if let Writer::Stream(slot) = self {
            *slot.lock().map_err(|_| poisoned())? = Some(stream);
        }
        Ok(())
    }
}

fn poisoned() -> io::Error {
    io::Error::other("a thread panicked while holding the MAVLink writer")
}
