//! The simulated copter on a real socket: a thread that steps the firmware on the monotonic clock
//! and talks MAVLink (1 or 2, replying in the version it last heard) through rust-mavlink.
//!
//! The sockets are bound here with std, then handed to rust-mavlink (`UdpConfig::from_socket`,
//! `TcpConfig::from_stream`), so port 0 works and the bound address is known before a client
//! starts, and so each wait for a message ends when the next model step is due.

use std::io::{self, ErrorKind};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxhunt_core::{ConfigError, Ne, Pose};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{
    Connectable, Connection, MAVLinkMessageRaw, MavConnection, MavHeader, Message, TcpConfig, UdpConfig,
    UdpMode,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tracing::{debug, info, warn};

use super::endpoint::Endpoint;
use super::firmware::{COMPONENT_ID, CopterStatus, Firmware, SYSTEM_ID};
use super::model::{CopterModel, ModelConfig};
use crate::geodesy::LatLon;

/// Why the simulated copter could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimVehicleError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{what} {endpoint}: {source}")]
    Io {
        what: &'static str,
        endpoint: Endpoint,
        #[source]
        source: io::Error,
    },
    #[error("the ground station at {0} closed the connection")]
    PeerClosed(Endpoint),
    #[error("the sim-vehicle thread panicked")]
    Panicked,
}

/// Everything the simulated copter needs to start.
#[derive(Debug, Clone)]
pub struct SimVehicleConfig {
    pub endpoint: Endpoint,
    /// Home: the origin of LOCAL_POSITION_NED, where RTL returns, and where the copter starts.
    pub home: LatLon,
    pub model: ModelConfig,
    /// Start this high, armed and in GUIDED; 0 starts landed, disarmed, in STABILIZE.
    pub start_alt_m: f64,
    pub start_heading_deg: f64,
    /// Seeds the wind gusts and the GPS error.
    pub seed: u64,
    /// How often the dynamics are stepped (and telemetry checked for being due), in simulated time.
    pub step_hz: f64,
    /// Simulated seconds per wall-clock second: above 1 the copter flies (and streams, and times out
    /// its setpoints) faster than real time, for a demo whose other parts share the same scaled clock.
    pub time_scale: f64,
}

impl SimVehicleConfig {
    pub fn new(endpoint: Endpoint, home: LatLon) -> Self {
        Self {
            endpoint,
            home,
            model: ModelConfig::default(),
            start_alt_m: 0.0,
            start_heading_deg: 0.0,
            seed: 0,
            step_hz: 50.0,
            time_scale: 1.0,
        }
    }
}

/// A running simulated copter. Dropping it stops it too; `shutdown` also reports how it ended.
#[derive(Debug)]
pub struct SimVehicle {
    endpoint: Endpoint,
    local_addr: SocketAddr,
    stop: Arc<AtomicBool>,
    status: Arc<Mutex<CopterStatus>>,
    thread: Option<JoinHandle<Result<(), SimVehicleError>>>,
}

impl SimVehicle {
    /// Binds (or connects) the socket, then runs the copter on its own thread.
    pub fn spawn(config: SimVehicleConfig) -> Result<Self, SimVehicleError> {
        if !(config.step_hz.is_finite() && config.step_hz >= 1.0) {
            return Err(ConfigError::new("step-hz", "a finite rate >= 1 Hz", config.step_hz).into());
        }
        if !(config.time_scale.is_finite() && config.time_scale > 0.0) {
            return Err(ConfigError::new("time-scale", "a finite factor > 0", config.time_scale).into());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let model = CopterModel::new(
            config.model,
            Pose::new(Ne::default(), config.start_heading_deg),
            config.start_alt_m,
            &mut rng,
        )?;
        let firmware = Firmware::new(model, config.home);
        let (transport, endpoint, local_addr) = Transport::open(config.endpoint)?;
        let stop = Arc::new(AtomicBool::new(false));
        let status = Arc::new(Mutex::new(firmware.status()));
        let runner = Runner {
            firmware,
            rng,
            pacer: Pacer::new(1.0 / config.step_hz, config.time_scale),
            stop: stop.clone(),
            status: status.clone(),
            endpoint,
        };
        let thread = std::thread::Builder::new()
            .name("sim-vehicle".into())
            .spawn(move || runner.run(transport))
            .map_err(|source| SimVehicleError::Io { what: "starting the thread for", endpoint, source })?;
        info!("sim-vehicle: ArduCopter (system {SYSTEM_ID}) on {endpoint}, local address {local_addr}");
        Ok(Self { endpoint, local_addr, stop, status, thread: Some(thread) })
    }

    /// The endpoint with its port resolved (port 0 becomes the one the OS chose).
    pub fn endpoint(&self) -> Endpoint {
        self.endpoint
    }

    /// This end's socket address.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// What a ground station on this machine opens to reach it, e.g. `udpout:127.0.0.1:14560`.
    pub fn peer_address(&self) -> String {
        self.endpoint.peer_address()
    }

    /// The true state, mode and arming, as of the last model step.
    pub fn status(&self) -> CopterStatus {
        *self.status.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Stops the copter and waits for its thread (at most one model step).
    pub fn shutdown(mut self) -> Result<(), SimVehicleError> {
        self.stop.store(true, Ordering::Release);
        self.join()
    }

    /// Runs until the copter stops by itself (an I/O error, a TCP ground station leaving a `tcp:`
    /// link); for a foreground `sim-vehicle`, that is until the process is interrupted.
    pub fn wait(mut self) -> Result<(), SimVehicleError> {
        self.join()
    }

    fn join(&mut self) -> Result<(), SimVehicleError> {
        match self.thread.take() {
            Some(thread) => thread.join().unwrap_or(Err(SimVehicleError::Panicked)),
            None => Ok(()),
        }
    }
}

impl Drop for SimVehicle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Err(e) = self.join() {
            warn!("sim-vehicle: {e}");
        }
    }
}

/// The opened socket, before rust-mavlink wraps it.
enum Transport {
    Udp(UdpSocket, UdpMode),
    TcpListener(TcpListener),
    Tcp(TcpStream),
}

impl Transport {
    fn open(endpoint: Endpoint) -> Result<(Self, Endpoint, SocketAddr), SimVehicleError> {
        let io = |what| move |source| SimVehicleError::Io { what, endpoint, source };
        match endpoint {
            Endpoint::UdpIn(addr) => {
                let socket = UdpSocket::bind(addr).map_err(io("binding"))?;
                let local = socket.local_addr().map_err(io("binding"))?;
                Ok((Transport::Udp(socket, UdpMode::Udpin), Endpoint::UdpIn(local), local))
            }
            Endpoint::UdpOut(addr) => {
                let any: SocketAddr =
                    if addr.is_ipv4() { ([0, 0, 0, 0], 0).into() } else { ([0u16; 8], 0).into() };
                let socket = UdpSocket::bind(any).map_err(io("binding a socket for"))?;
                socket.connect(addr).map_err(io("connecting to"))?;
                let local = socket.local_addr().map_err(io("binding a socket for"))?;
                Ok((Transport::Udp(socket, UdpMode::Udpout), endpoint, local))
            }
            Endpoint::TcpIn(addr) => {
                let listener = TcpListener::bind(addr).map_err(io("listening on"))?;
                listener.set_nonblocking(true).map_err(io("listening on"))?;
                let local = listener.local_addr().map_err(io("listening on"))?;
                Ok((Transport::TcpListener(listener), Endpoint::TcpIn(local), local))
            }
            Endpoint::TcpOut(addr) => {
                let stream =
                    TcpStream::connect_timeout(&addr, Duration::from_secs(5)).map_err(io("connecting to"))?;
                let local = stream.local_addr().map_err(io("connecting to"))?;
                Ok((Transport::Tcp(stream), endpoint, local))
            }
        }
    }
}

/// Steps the firmware to keep up with the monotonic clock (scaled by `time_scale`).
struct Pacer {
    start: Instant,
    step_s: f64,
    time_scale: f64,
    steps_done: u64,
}

impl Pacer {
    fn new(step_s: f64, time_scale: f64) -> Self {
        Self { start: Instant::now(), step_s, time_scale, steps_done: 0 }
    }

    /// Simulated seconds since the start.
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64() * self.time_scale
    }

    /// Wall time until the next step is due, at least a millisecond (a zero read timeout blocks).
    fn until_next(&self) -> Duration {
        let next_s = (self.steps_done + 1) as f64 * self.step_s;
        Duration::from_secs_f64(((next_s - self.now_s()) / self.time_scale).max(1e-3))
    }

    /// Steps the firmware over the steps now due, in one call (the model splits it); whether any were.
    fn advance(&mut self, firmware: &mut Firmware, rng: &mut ChaCha8Rng) -> bool {
        let due = (self.now_s() / self.step_s).floor() as u64;
        if due <= self.steps_done {
            return false;
        }
        firmware.step((due - self.steps_done) as f64 * self.step_s, rng);
        self.steps_done = due;
        true
    }
}

/// How bytes arrive: whole datagrams (UDP) or a stream that can end (TCP).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Framing {
    Datagrams,
    Stream,
}

/// How serving one connection ended.
enum Ended {
    Stopped,
    Disconnected,
}

/// The copter thread's state.
struct Runner {
    firmware: Firmware,
    rng: ChaCha8Rng,
    pacer: Pacer,
    stop: Arc<AtomicBool>,
    status: Arc<Mutex<CopterStatus>>,
    endpoint: Endpoint,
}

impl Runner {
    fn run(mut self, transport: Transport) -> Result<(), SimVehicleError> {
        let endpoint = self.endpoint;
        let io = |what| move |source| SimVehicleError::Io { what, endpoint, source };
        match transport {
            Transport::Udp(socket, mode) => {
                let timeouts = socket.try_clone().map_err(io("opening"))?;
                let config = UdpConfig::from_socket(socket, mode).map_err(io("opening"))?;
                let mut conn = config.connect::<MavMessage>().map_err(io("opening"))?;
                self.serve(&mut conn, Framing::Datagrams, &|d| timeouts.set_read_timeout(Some(d))).map(|_| ())
            }
            Transport::Tcp(stream) => match self.serve_stream(stream)? {
                Ended::Stopped => Ok(()),
                Ended::Disconnected => Err(SimVehicleError::PeerClosed(endpoint)),
            },
            Transport::TcpListener(listener) => loop {
                if self.stop.load(Ordering::Acquire) {
                    return Ok(());
                }
                match listener.accept() {
                    Ok((stream, peer)) => {
                        info!("sim-vehicle: ground station {peer} connected");
                        match self.serve_stream(stream)? {
                            Ended::Stopped => return Ok(()),
                            Ended::Disconnected => info!("sim-vehicle: ground station {peer} left"),
                        }
                    }
                    Err(e) if e.kind() == ErrorKind::WouldBlock => {
                        // Nobody to talk to yet: keep flying, and look again at the next step.
                        self.tick_unconnected();
                        std::thread::sleep(self.pacer.until_next());
                    }
                    Err(e) => return Err(io("accepting on")(e)),
                }
            },
        }
    }

    fn serve_stream(&mut self, stream: TcpStream) -> Result<Ended, SimVehicleError> {
        let endpoint = self.endpoint;
        let io = |source| SimVehicleError::Io { what: "serving", endpoint, source };
        // An accepted socket may inherit the listener's non-blocking mode on some systems.
        stream.set_nonblocking(false).map_err(io)?;
        let timeouts = stream.try_clone().map_err(io)?;
        let mut conn = TcpConfig::from_stream(stream).map_err(io)?.connect::<MavMessage>().map_err(io)?;
        self.serve(&mut conn, Framing::Stream, &|d| timeouts.set_read_timeout(Some(d)))
    }

    fn tick_unconnected(&mut self) {
        if self.pacer.advance(&mut self.firmware, &mut self.rng) {
            self.publish();
        }
    }

    fn publish(&self) {
        *self.status.lock().unwrap_or_else(PoisonError::into_inner) = self.firmware.status();
    }

    /// Serves one connection until told to stop or the peer goes away.
    fn serve(
        &mut self,
        conn: &mut Connection<MavMessage>,
        framing: Framing,
        set_read_timeout: &dyn Fn(Duration) -> io::Result<()>,
    ) -> Result<Ended, SimVehicleError> {
        let endpoint = self.endpoint;
        conn.set_allow_recv_any_version(true);
        loop {
            if self.stop.load(Ordering::Acquire) {
                return Ok(Ended::Stopped);
            }
            set_read_timeout(self.pacer.until_next()).map_err(|source| SimVehicleError::Io {
                what: "serving",
                endpoint,
                source,
            })?;
            match conn.recv_raw() {
                Ok(raw) => self.receive(conn, &raw),
                Err(MessageReadError::Io(e)) => match e.kind() {
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted => {}
                    // An empty datagram reads as end of file; UDP has no end.
                    ErrorKind::UnexpectedEof if framing == Framing::Datagrams => {
                        debug!("sim-vehicle: empty datagram skipped")
                    }
                    ErrorKind::UnexpectedEof
                    | ErrorKind::ConnectionReset
                    | ErrorKind::ConnectionAborted
                    | ErrorKind::BrokenPipe => return Ok(Ended::Disconnected),
                    // UDP: the ground station's port was closed (an ICMP error); it may come back.
                    ErrorKind::ConnectionRefused => debug!("sim-vehicle: peer not listening"),
                    _ => warn!("sim-vehicle: receiving: {e}"),
                },
                Err(MessageReadError::Parse(e)) => warn!("sim-vehicle: malformed message skipped: {e}"),
            }
            if self.pacer.advance(&mut self.firmware, &mut self.rng) {
                self.publish();
                let now_s = self.pacer.now_s();
                for msg in self.firmware.telemetry(now_s, &mut self.rng) {
                    send(conn, &msg);
                }
            }
        }
    }

    /// One frame in: decode it, answer in the version it came in (as ArduPilot does per channel).
    fn receive(&mut self, conn: &mut Connection<MavMessage>, raw: &MAVLinkMessageRaw) {
        let version = raw.version();
        if version != conn.protocol_version() {
            info!("sim-vehicle: peer speaks MAVLink {version:?}; replying in it");
            conn.set_protocol_version(version);
        }
        let from = MavHeader {
            system_id: raw.system_id(),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        match MavMessage::parse(version, raw.message_id(), raw.payload()) {
            Ok(msg) => {
                let replies = self.firmware.handle(self.pacer.now_s(), &from, &msg);
                // Before the replies go out, so whoever reads an ack sees its effect in `status`.
                self.publish();
                for reply in replies {
                    send(conn, &reply);
                }
            }
            Err(e) => warn!(
                "sim-vehicle: message {} from {}/{} does not decode ({e}); skipped",
                raw.message_id(),
                from.system_id,
                from.component_id
            ),
        }
    }
}

fn send(conn: &Connection<MavMessage>, msg: &MavMessage) {
    let header = MavHeader { system_id: u32::from(SYSTEM_ID), component_id: COMPONENT_ID, sequence: 0 };
    if let Err(e) = conn.send(&header, msg) {
        match e {
            mavlink::error::MessageWriteError::Io(e) if e.kind() == ErrorKind::ConnectionRefused => {
                debug!("sim-vehicle: peer not listening")
            }
            e => warn!("sim-vehicle: sending {}: {e}", msg.message_name()),
        }
    }
}
