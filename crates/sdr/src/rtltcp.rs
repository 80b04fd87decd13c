//! rtl_tcp: the client source and a server that serves any source.
//!
//! Protocol (osmocom rtl_tcp): on connect the server sends a 12-byte greeting, `RTL0` + tuner type (u32
//! big-endian) + number of gain steps (u32 big-endian), then streams interleaved u8 I/Q. The client sends
//! 5-byte commands: a command byte and a u32 big-endian parameter.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::mpsc;
use std::time::Duration;

use num_complex::Complex32;

use crate::address::{Address, freq_mhz_to_hz, rate_hz};
use crate::format::{SampleFormat, encode_cu8};
use crate::paced::Pacer;
use crate::source::{IqSource, SdrError};

pub const MAGIC: [u8; 4] = *b"RTL0";
/// rtl_tcp's tuner type numbers.
pub const TUNER_R820T: u32 = 5;
/// The R820T's number of gain steps, which rtl_tcp reports for it.
pub const R820T_GAIN_COUNT: u32 = 29;

/// The server's 12-byte greeting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Greeting {
    pub tuner_type: u32,
    pub gain_count: u32,
}

impl Greeting {
    pub fn parse(bytes: &[u8; 12]) -> Result<Self, String> {
        if bytes[..4] != MAGIC {
            return Err(format!(
                "expected the 12-byte greeting starting with \"RTL0\", got {:02x?}",
                &bytes[..4]
            ));
        }
        let word = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        Ok(Self { tuner_type: word(4), gain_count: word(8) })
    }

    pub fn encode(&self) -> [u8; 12] {
        let mut out = [0u8; 12];
        out[..4].copy_from_slice(&MAGIC);
        out[4..8].copy_from_slice(&self.tuner_type.to_be_bytes());
        out[8..].copy_from_slice(&self.gain_count.to_be_bytes());
        out
    }
}

/// A client command. Values are as rtl_tcp sends them (gain in tenths of dB, ppm as i32 bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    SetFrequency(u32),
    SetSampleRate(u32),
    /// 0 automatic, 1 manual.
    SetGainMode(u32),
    SetGain(i32),
    SetFreqCorrection(i32),
    SetAgcMode(u32),
    SetBiasTee(u32),
    /// Any other command byte (IF gain, test mode, direct sampling, ...): accepted and ignored.
    Other(u8, u32),
}

impl Command {
    pub fn parse(bytes: &[u8; 5]) -> Self {
        let value = u32::from_be_bytes([bytes[1], bytes[2], bytes[3], bytes[4]]);
        match bytes[0] {
            0x01 => Self::SetFrequency(value),
            0x02 => Self::SetSampleRate(value),
            0x03 => Self::SetGainMode(value),
            0x04 => Self::SetGain(value as i32),
            0x05 => Self::SetFreqCorrection(value as i32),
            0x08 => Self::SetAgcMode(value),
            0x0e => Self::SetBiasTee(value),
            other => Self::Other(other, value),
        }
    }

    pub fn encode(&self) -> [u8; 5] {
        let (code, value) = match *self {
            Self::SetFrequency(v) => (0x01, v),
            Self::SetSampleRate(v) => (0x02, v),
            Self::SetGainMode(v) => (0x03, v),
            Self::SetGain(v) => (0x04, v as u32),
            Self::SetFreqCorrection(v) => (0x05, v as u32),
            Self::SetAgcMode(v) => (0x08, v),
            Self::SetBiasTee(v) => (0x0e, v),
            Self::Other(code, v) => (code, v),
        };
        let mut out = [code, 0, 0, 0, 0];
        out[1..].copy_from_slice(&value.to_be_bytes());
        out
    }
}

/// Tuning and gain for a dongle behind rtl_tcp or on USB (`rtlsdr:`), from address options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunerSettings {
    pub center_freq_hz: f64,
    pub sample_rate_hz: f64,
    /// Fixed manual gain; `None` for the tuner's automatic gain.
    pub gain_db: Option<f64>,
    pub ppm: i32,
    pub bias_tee: bool,
}

impl TunerSettings {
    /// Reads `freq_mhz` (default 100), `rate_hz` (2.4e6), `gain_db` (a number or `auto`, default 30),
    /// `ppm` (0) and `bias_tee` (0).
    pub(crate) fn from_address(address: &mut Address) -> Result<Self, SdrError> {
        let center_freq_hz = freq_mhz_to_hz(address, "freq_mhz")?.unwrap_or(100e6);
        let sample_rate_hz = rate_hz(address, 2.4e6)?;
        let gain_db = match address.take("gain_db").as_deref() {
            None => Some(30.0),
            Some("auto") => None,
            Some(raw) => {
                Some(raw.parse::<f64>().ok().filter(|g| (-10.0..=60.0).contains(g)).ok_or_else(|| {
                    SdrError::out_of_range(
                        &format!("{} option gain_db", address.scheme),
                        "-10 ..= 60 dB or auto",
                        raw,
                    )
                })?)
            }
        };
        let ppm = match address.take_f64("ppm")? {
            None => 0,
            Some(p) if p.fract() == 0.0 && p.abs() <= 1000.0 => p as i32,
            Some(p) => return Err(SdrError::out_of_range("ppm", "an integer in -1000 ..= 1000", p)),
        };
        let bias_tee = address.take_bool("bias_tee")?.unwrap_or(false);
        Ok(Self { center_freq_hz, sample_rate_hz, gain_db, ppm, bias_tee })
    }
}

fn freq_u32(freq_hz: f64) -> Result<u32, SdrError> {
    if freq_hz.is_finite() && freq_hz >= 1.0 && freq_hz <= u32::MAX as f64 {
        Ok(freq_hz.round() as u32)
    } else {
        Err(SdrError::out_of_range("frequency", "1 Hz ..= 4.29 GHz (rtl_tcp sends a u32 in Hz)", freq_hz))
    }
}

/// An rtl_tcp client.
pub struct RtlTcpSource {
    peer: String,
    stream: TcpStream,
    greeting: Greeting,
    settings: TunerSettings,
    bytes: Vec<u8>,
    /// An I byte whose Q has not arrived yet.
    pending: Option<u8>,
}

impl RtlTcpSource {
    pub(crate) fn open_address(mut address: Address) -> Result<Self, SdrError> {
        let settings = TunerSettings::from_address(&mut address)?;
        address.finish()?;
        Self::connect(&address.body, settings)
    }

    /// Connects, checks the greeting and sends the tuning: sample rate, frequency, manual gain (or
    /// auto), RTL AGC off, ppm, bias-tee.
    pub fn connect(peer: &str, settings: TunerSettings) -> Result<Self, SdrError> {
        let io = |context: &str| {
            let context = format!("rtl_tcp {peer}: {context}");
            move |source| SdrError::Io { context, source }
        };
        let addrs: Vec<SocketAddr> = peer.to_socket_addrs().map_err(io("resolving"))?.collect();
        let first = addrs
            .first()
            .ok_or_else(|| SdrError::Protocol { peer: peer.into(), reason: "no address".into() })?;
        let mut stream =
            TcpStream::connect_timeout(first, Duration::from_secs(5)).map_err(io("connecting"))?;
        stream.set_nodelay(true).map_err(io("configuring the socket"))?;
        stream.set_read_timeout(Some(Duration::from_secs(5))).map_err(io("configuring the socket"))?;
        let mut hello = [0u8; 12];
        stream.read_exact(&mut hello).map_err(|e| SdrError::Protocol {
            peer: peer.into(),
            reason: format!("no 12-byte RTL0 greeting ({e})"),
        })?;
        let greeting =
            Greeting::parse(&hello).map_err(|reason| SdrError::Protocol { peer: peer.into(), reason })?;
        let mut source =
            Self { peer: peer.into(), stream, greeting, settings, bytes: Vec::new(), pending: None };
        let rate = settings.sample_rate_hz.round() as u32;
        source.send(Command::SetSampleRate(rate))?;
        source.send(Command::SetFrequency(freq_u32(settings.center_freq_hz)?))?;
        match settings.gain_db {
            Some(gain_db) => {
                source.send(Command::SetGainMode(1))?;
                source.send(Command::SetGain((gain_db * 10.0).round() as i32))?;
            }
            None => source.send(Command::SetGainMode(0))?,
        }
        source.send(Command::SetAgcMode(0))?;
        if settings.ppm != 0 {
            source.send(Command::SetFreqCorrection(settings.ppm))?;
        }
        if settings.bias_tee {
            source.send(Command::SetBiasTee(1))?;
        }
        Ok(source)
    }

    pub fn greeting(&self) -> Greeting {
        self.greeting
    }

    pub fn send(&mut self, command: Command) -> Result<(), SdrError> {
        self.stream.write_all(&command.encode()).map_err(|source| SdrError::Io {
            context: format!("rtl_tcp {}: sending {command:?}", self.peer),
            source,
        })
    }
}

impl IqSource for RtlTcpSource {
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError> {
        if buf.is_empty() {
            return Ok(0);
        }
        let context = || format!("rtl_tcp {}: reading samples", self.peer);
        self.stream
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))
            .map_err(|source| SdrError::Io { context: context(), source })?;
        self.bytes.clear();
        self.bytes.extend(self.pending.take());
        let mut have = self.bytes.len();
        self.bytes.resize(buf.len() * 2, 0);
        // A lone byte is half a sample: keep reading until a whole pair is here.
        while have < 2 {
            match self.stream.read(&mut self.bytes[have..]) {
                // Peer closed; a dangling half sample is dropped with the stream.
                Ok(0) => return Ok(0),
                Ok(n) => have += n,
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    self.pending = (have == 1).then_some(self.bytes[0]);
                    return Err(SdrError::Timeout);
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(source) => return Err(SdrError::Io { context: context(), source }),
            }
        }
        if have % 2 == 1 {
            self.pending = Some(self.bytes[have - 1]);
        }
        Ok(SampleFormat::Cu8.decode(&self.bytes[..have - have % 2], buf))
    }
    fn sample_rate_hz(&self) -> f64 {
        self.settings.sample_rate_hz
    }
    fn center_freq_hz(&self) -> f64 {
        self.settings.center_freq_hz
    }
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        self.send(Command::SetFrequency(freq_u32(freq_hz)?))?;
        self.settings.center_freq_hz = freq_hz;
        Ok(())
    }
    fn set_sample_rate_hz(&mut self, rate_hz: f64) -> Result<(), SdrError> {
        if !(rate_hz > 0.0 && rate_hz <= 10e6) {
            return Err(SdrError::out_of_range("sample rate", "(0, 10e6] samples/s", rate_hz));
        }
        self.send(Command::SetSampleRate(rate_hz.round() as u32))?;
        self.settings.sample_rate_hz = rate_hz;
        Ok(())
    }
    fn is_live(&self) -> bool {
        true
    }
    fn describe(&self) -> String {
        format!("rtltcp:{}", self.peer)
    }
}

/// Why [`RtlTcpServer::serve_one`] returned.
#[derive(Debug, PartialEq, Eq)]
pub enum ServeEnd {
    ClientLeft,
    SourceEnded,
}

/// An rtl_tcp server streaming any source to one client at a time.
pub struct RtlTcpServer {
    listener: TcpListener,
    source: Box<dyn IqSource>,
    /// Pace a recording or simulation to its sample rate, as a dongle would be.
    throttle: bool,
}

impl RtlTcpServer {
    pub fn bind(listen: &str, source: Box<dyn IqSource>) -> Result<Self, SdrError> {
        let listener = TcpListener::bind(listen).map_err(|source| SdrError::Io {
            context: format!("rtl_tcp server: binding {listen}"),
            source,
        })?;
        let throttle = !source.is_live();
        Ok(Self { listener, source, throttle })
    }

    /// Streams as fast as the client reads instead of at the sample rate.
    pub fn without_throttle(mut self) -> Self {
        self.throttle = false;
        self
    }

    pub fn local_addr(&self) -> Result<SocketAddr, SdrError> {
        self.listener
            .local_addr()
            .map_err(|source| SdrError::Io { context: "rtl_tcp server: local address".into(), source })
    }

    /// Accepts one client and streams to it until it leaves or the source ends.
    pub fn serve_one(&mut self) -> Result<ServeEnd, SdrError> {
        let io = |context: &'static str| {
            move |source| SdrError::Io { context: format!("rtl_tcp server: {context}"), source }
        };
        let (mut stream, peer) = self.listener.accept().map_err(io("accepting"))?;
        tracing::info!(%peer, source = %self.source.describe(), "rtl_tcp client connected");
        stream.set_nodelay(true).map_err(io("configuring the socket"))?;
        let greeting = Greeting { tuner_type: TUNER_R820T, gain_count: R820T_GAIN_COUNT };
        if stream.write_all(&greeting.encode()).is_err() {
            return Ok(ServeEnd::ClientLeft);
        }
        let (tx, commands) = mpsc::channel();
        let (closed_tx, client_closed) = mpsc::channel::<()>();
        let mut command_stream = stream.try_clone().map_err(io("cloning the socket"))?;
        std::thread::spawn(move || {
            let mut bytes = [0u8; 5];
            while command_stream.read_exact(&mut bytes).is_ok() {
                if tx.send(Command::parse(&bytes)).is_err() {
                    break;
                }
            }
            let _ = closed_tx.send(());
        });
        let mut samples = vec![Complex32::default(); 16_384];
        let mut bytes = Vec::with_capacity(samples.len() * 2);
        // Each client's stream is paced from its own first read.
        let mut pacer = self.throttle.then(Pacer::default);
        let poll = Duration::from_millis(200);
        loop {
            while let Ok(command) = commands.try_recv() {
                if let (Command::SetSampleRate(_), Some(pacer)) = (&command, pacer.as_mut()) {
                    pacer.restart();
                }
                self.apply(command);
            }
            let want = match pacer.as_mut() {
                Some(pacer) => pacer.allowance(samples.len(), self.source.sample_rate_hz(), poll),
                None => samples.len(),
            };
            if want == 0 {
                continue;
            }
            let n = match self.source.read(&mut samples[..want], poll) {
                Ok(0) => {
                    // Close our half only, so commands the client is still sending do not hit a reset
                    // socket, and give the client a moment to read the end and hang up.
                    let _ = stream.shutdown(std::net::Shutdown::Write);
                    let _ = client_closed.recv_timeout(Duration::from_secs(5));
                    // Apply what arrived meanwhile, so every command the client sent is handled.
                    while let Ok(command) = commands.try_recv() {
                        self.apply(command);
                    }
                    return Ok(ServeEnd::SourceEnded);
                }
                Ok(n) => n,
                Err(SdrError::Timeout) => continue,
                Err(e) => return Err(e),
            };
            encode_cu8(&samples[..n], &mut bytes);
            if stream.write_all(&bytes).is_err() {
                tracing::info!(%peer, "rtl_tcp client left");
                return Ok(ServeEnd::ClientLeft);
            }
            if let Some(pacer) = pacer.as_mut() {
                pacer.released(n);
            }
        }
    }

    fn apply(&mut self, command: Command) {
        let result = match command {
            Command::SetFrequency(hz) => self.source.set_center_freq_hz(hz as f64),
            Command::SetSampleRate(rate) => self.source.set_sample_rate_hz(rate as f64),
            other => {
                tracing::debug!(?other, "rtl_tcp command has no effect on {}", self.source.describe());
                Ok(())
            }
        };
        if let Err(e) = result {
            tracing::warn!(?command, "rtl_tcp command ignored: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn greeting_round_trips_and_rejects_other_magic() {
        let g = Greeting { tuner_type: TUNER_R820T, gain_count: 29 };
        let bytes = g.encode();
        assert_eq!(&bytes, b"RTL0\0\0\0\x05\0\0\0\x1d");
        assert_eq!(Greeting::parse(&bytes), Ok(g));
        assert!(Greeting::parse(b"HTTP/1.1 200").unwrap_err().contains("RTL0"));
    }

    #[test]
    fn commands_are_byte_exact() {
        assert_eq!(Command::SetFrequency(432_700_000).encode(), [0x01, 0x19, 0xca, 0x7a, 0x60]);
        assert_eq!(Command::SetGain(-10).encode(), [0x04, 0xff, 0xff, 0xff, 0xf6]);
        assert_eq!(Command::parse(&[0x0e, 0, 0, 0, 1]), Command::SetBiasTee(1));
    }

    proptest! {
        #[test]
        fn any_greeting_bytes_parse_or_error(bytes in any::<[u8; 12]>()) {
            if let Ok(g) = Greeting::parse(&bytes) {
                prop_assert_eq!(g.encode(), bytes);
            } else {
                prop_assert!(bytes[..4] != MAGIC);
            }
        }

        #[test]
        fn any_command_bytes_round_trip(bytes in any::<[u8; 5]>()) {
            prop_assert_eq!(Command::parse(&bytes).encode(), bytes);
        }
    }
}
