//! The MAVLink link to one autopilot: open it from an address string, wait for the vehicle, read
//! its telemetry, send setpoints (through the [`Streamer`](crate::Streamer) only) and, when asked
//! explicitly, mode changes, arming, takeoff, RTL and LAND.
//!
//! Two threads run behind a `Link`: one reads and decodes frames, one sends our HEARTBEAT at 1 Hz
//! and asks for the telemetry streams. Frames are judged by its gate: the first autopilot heard
//! (or `target_system`) is locked onto, everything from another system id is rejected with one
//! warning per id, duplicated and reordered telemetry is dropped.
//!
//! Out, unless a version is forced: MAVLink 2 until the vehicle is heard, then the version of its
//! latest frame. Peers follow what they hear (the sim copter answers in the version it last heard,
//! pymavlink switches to 2 on a 2 frame, ArduPilot upgrades a channel when it hears 2), so a first
//! MAVLink 1 heartbeat from us could pull the vehicle down to 1, we would mirror it, and the whole
//! session would stay on 1. A MAVLink-1-only vehicle cannot parse our first frames, but it sends
//! its heartbeats anyway: the first one switches us to 1, and from then on it understands us.

mod address;
mod codec;
mod gate;
mod streams;
mod transport;

use std::collections::VecDeque;
use std::io;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxhunt_core::Action;
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavResult};
use mavlink::{MavHeader, MavlinkVersion, Message};

pub use address::LinkAddress;
pub use codec::{Attitude, GpsStatus, Heartbeat, LocalPosition, PositionFix, SystemTime, Telemetry};

use crate::clock::Clock;
use crate::event::{Event, EventKind, StreamRequest};
use crate::mode::{Autopilot, FlightMode, arducopter, px4};
use gate::{Admit, Gate};
use streams::StreamRequests;
use transport::{Read1, Reader, Writer};

/// Which MAVLink version to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProtocolVersion {
    /// MAVLink 2 until the vehicle is heard, then the version of its latest frame.
    #[default]
    Auto,
    V1,
    V2,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LinkOptions {
    /// Our system id. Onboard computers conventionally share the autopilot's (1 by default), and
    /// staying off 255 keeps foxhunt's heartbeat from counting as the pilot's ground station.
    pub system_id: u8,
    /// Our component id; MAV_COMP_ID_ONBOARD_COMPUTER (191) by default.
    pub component_id: u8,
    /// Lock onto this system id only; `None`: the first autopilot heard.
    pub target_system: Option<u8>,
    pub version: ProtocolVersion,
    /// Position and attitude are asked for at this rate.
    pub stream_rate_hz: f64,
    /// For `tcp:` clients.
    pub connect_timeout: Duration,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self {
            system_id: 1,
            component_id: 191,
            target_system: None,
            version: ProtocolVersion::Auto,
            stream_rate_hz: 10.0,
            connect_timeout: Duration::from_secs(5),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("MAVLink address {address:?}: {reason}")]
    BadAddress { address: String, reason: String },
    #[error("MAVLink {address}: cannot open: {source}")]
    Open { address: String, source: io::Error },
    #[error("MAVLink {address}: {what} within {waited_s:.1} s ({heard})")]
    Timeout { address: String, what: &'static str, waited_s: f64, heard: String },
    #[error("MAVLink {address}: the link closed: {reason}")]
    Closed { address: String, reason: String },
    #[error("MAVLink {address}: no vehicle yet; wait_for_vehicle first")]
    NoVehicle { address: String },
    #[error("MAVLink {address}: send failed: {source}")]
    Send { address: String, source: io::Error },
    #[error("MAVLink {address}: {command} not acknowledged within {waited_s:.1} s")]
    CommandTimeout { address: String, command: String, waited_s: f64 },
    #[error("MAVLink {address}: the autopilot refused {command}: {result}")]
    CommandRefused { address: String, command: String, result: String },
    #[error("MAVLink {address}: {what} is not possible with autopilot {autopilot:?}")]
    Unsupported { address: String, what: String, autopilot: Autopilot },
    #[error("MAVLink option {name}: expected {expected}, got {value}")]
    Option { name: &'static str, expected: &'static str, value: String },
}

/// The autopilot the link locked onto.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VehicleInfo {
    pub system_id: u8,
    pub component_id: u8,
    pub autopilot: Autopilot,
    /// Its mode when it was found.
    pub mode: FlightMode,
    pub armed: bool,
    /// The MAVLink version of its first heartbeat.
    pub mavlink_version: u8,
}

/// Counts of what arrived and what was made of it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LinkStats {
    /// CRC-valid frames (garbage and broken frames never get this far).
    pub frames: u64,
    /// Frames of a known id whose payload did not decode (an unknown enum value, say).
    pub undecodable: u64,
    /// Messages that decoded but were refused (no position yet, a value out of range).
    pub refused: u64,
    /// Duplicated or reordered telemetry dropped.
    pub stale: u64,
    /// Frames from another system than the locked vehicle.
    pub foreign: u64,
    /// Frames from the locked vehicle, by the MAVLink version they came in.
    pub vehicle_v1: u64,
    pub vehicle_v2: u64,
    pub sent: u64,
    pub send_failures: u64,
}

/// The latest of everything, at one moment.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    pub vehicle: Option<VehicleInfo>,
    pub heartbeat: Option<Heartbeat>,
    pub position: Option<PositionFix>,
    pub attitude: Option<Attitude>,
    pub local_position: Option<LocalPosition>,
    /// The latest GPS_RAW_INT and SYSTEM_TIME, when the autopilot sends them (see
    /// [`Link::request_message_interval`]); absent from journals written before they were kept.
    #[serde(default)]
    pub gps: Option<GpsStatus>,
    #[serde(default)]
    pub system_time: Option<SystemTime>,
    pub stats: LinkStats,
}

#[derive(Debug, Clone, Copy)]
struct Ack {
    command: MavCmd,
    result: MavResult,
    time_s: f64,
}

struct State {
    gate: Gate,
    snapshot: Snapshot,
    version_out: MavlinkVersion,
    subscribers: Vec<Sender<Telemetry>>,
    streams: StreamRequests,
    acks: VecDeque<Ack>,
    events: VecDeque<Event>,
    /// Why the reader stopped, once it has.
    closed: Option<String>,
}

pub(crate) struct Inner {
    address: String,
    options: LinkOptions,
    clock: Clock,
    writer: Writer,
    local_addr: Option<SocketAddr>,
    sequence: AtomicU8,
    state: Mutex<State>,
    changed: Condvar,
    stop: AtomicBool,
}

/// An open link. Dropping it stops its threads.
pub struct Link {
    inner: Arc<Inner>,
    stop: Option<Sender<()>>,
    threads: Vec<JoinHandle<()>>,
}

impl Link {
    /// Opens `address` (see [`LinkAddress`]) and starts listening. Returns once the transport is
    /// open; the vehicle is found by [`Link::wait_for_vehicle`].
    pub fn open(address: &str, options: LinkOptions) -> Result<Link, LinkError> {
        let parsed = LinkAddress::parse(address)?;
        if !(options.stream_rate_hz.is_finite()
            && options.stream_rate_hz > 0.0
            && options.stream_rate_hz <= 1000.0)
        {
            return Err(LinkError::Option {
                name: "stream-rate-hz",
                expected: "a rate in (0, 1000] Hz",
                value: options.stream_rate_hz.to_string(),
            });
        }
        let address = parsed.to_string();
        let (reader, writer, local_addr) = transport::open(&parsed, options.connect_timeout)
            .map_err(|source| LinkError::Open { address: address.clone(), source })?;
        let version_out = match options.version {
            ProtocolVersion::Auto | ProtocolVersion::V2 => MavlinkVersion::V2,
            ProtocolVersion::V1 => MavlinkVersion::V1,
        };
        let inner = Arc::new(Inner {
            state: Mutex::new(State {
                gate: Gate::new(options.target_system),
                snapshot: Snapshot::default(),
                version_out,
                subscribers: Vec::new(),
                streams: StreamRequests::new(),
                acks: VecDeque::new(),
                events: VecDeque::new(),
                closed: None,
            }),
            address,
            options,
            clock: Clock::start(),
            writer,
            local_addr,
            sequence: AtomicU8::new(0),
            changed: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let (stop, stopped) = mpsc::channel();
        let spawn = |name: &str, run: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(name.into())
                .spawn(run)
                .map_err(|source| LinkError::Open { address: inner.address.clone(), source })
        };
        let reading = inner.clone();
        let keeping = inner.clone();
        let threads = vec![
            spawn("mavlink-rx", Box::new(move || reading.receive(reader)))?,
            spawn("mavlink-heartbeat", Box::new(move || keeping.keep_alive(stopped)))?,
        ];
        Ok(Link { inner, stop: Some(stop), threads })
    }

    /// The address as opened, in canonical form.
    pub fn address(&self) -> &str {
        &self.inner.address
    }

    /// The local socket address, for `udpin:`/`tcpin:` (port 0 binds one the OS picks).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.inner.local_addr
    }

    /// The flight's time base: every timestamp from this link is on it.
    pub fn clock(&self) -> Clock {
        self.inner.clock
    }

    /// Blocks until an autopilot's heartbeat locks the link, or `timeout` passes.
    pub fn wait_for_vehicle(&self, timeout: Duration) -> Result<VehicleInfo, LinkError> {
        self.inner.wait(timeout, "no autopilot heartbeat", |s| s.snapshot.vehicle)
    }

    /// Blocks until the vehicle's first position fix, or `timeout` passes.
    pub fn wait_for_position(&self, timeout: Duration) -> Result<PositionFix, LinkError> {
        self.inner.wait(timeout, "no position fix from the vehicle", |s| s.snapshot.position)
    }

    /// The latest telemetry and the link's counts.
    pub fn snapshot(&self) -> Snapshot {
        self.inner.lock().snapshot.clone()
    }

    /// Every telemetry message from the locked vehicle from now on, in arrival order. The channel
    /// closes when the link does.
    pub fn subscribe(&self) -> Receiver<Telemetry> {
        self.inner.subscribe()
    }

    /// Asks the vehicle to send message `message_id` at `rate_hz` (MAV_CMD_SET_MESSAGE_INTERVAL), once
    /// and without waiting for its acknowledgement: for messages beyond the flight's own streams,
    /// such as GPS_RAW_INT (24) and SYSTEM_TIME (2), which land in [`Snapshot::gps`] and
    /// [`Snapshot::system_time`] when they come.
    pub fn request_message_interval(&self, message_id: u32, rate_hz: f64) -> Result<(), LinkError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1000.0) {
            return Err(LinkError::Option {
                name: "message rate",
                expected: "a rate in (0, 1000] Hz",
                value: rate_hz.to_string(),
            });
        }
        let v = self.inner.vehicle()?;
        let params = codec::message_interval_params(message_id, rate_hz);
        let msg = codec::command_long(
            (v.system_id, v.component_id),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            params,
            0,
        );
        self.inner
            .send(&msg)
            .map(|_| ())
            .map_err(|source| LinkError::Send { address: self.inner.address.clone(), source })
    }

    /// The MAVLink version (1 or 2) the link sends in now.
    pub fn version_out(&self) -> u8 {
        version_number(self.inner.lock().version_out)
    }

    /// The events since the last call (the link's and the streamer's), oldest first.
    pub fn drain_events(&self) -> Vec<Event> {
        self.inner.lock().events.drain(..).collect()
    }

    /// The next event, waiting at most `timeout`.
    pub fn next_event(&self, timeout: Duration) -> Option<Event> {
        let deadline = Instant::now() + timeout;
        let mut state = self.inner.lock();
        loop {
            if let Some(event) = state.events.pop_front() {
                return Some(event);
            }
            let left = deadline.checked_duration_since(Instant::now()).filter(|d| !d.is_zero())?;
            state = self.inner.wait_changed(state, left);
        }
    }

    /// The mode foxhunt commands in for this vehicle: GUIDED (ArduPilot) or OFFBOARD (PX4).
    pub fn commanding_mode(&self) -> Result<FlightMode, LinkError> {
        let v = self.inner.vehicle()?;
        match v.autopilot {
            Autopilot::ArduPilot => Ok(FlightMode::new(Autopilot::ArduPilot, arducopter::GUIDED)),
            Autopilot::Px4 => Ok(FlightMode::new(Autopilot::Px4, px4::custom_mode(px4::OFFBOARD, 0))),
            other => Err(self.inner.unsupported("commanding", other)),
        }
    }

    /// Explicit only (never called by foxhunt on its own): MAV_CMD_DO_SET_MODE, acknowledged.
    pub fn set_mode(&self, mode: FlightMode, timeout: Duration) -> Result<(), LinkError> {
        let params = codec::set_mode_params(mode)
            .ok_or_else(|| self.inner.unsupported(&format!("setting mode {mode}"), mode.autopilot))?;
        self.inner.command(MavCmd::MAV_CMD_DO_SET_MODE, params, timeout)
    }

    /// Explicit only (`--takeoff-m`): arms the motors.
    pub fn arm(&self, timeout: Duration) -> Result<(), LinkError> {
        self.inner.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], timeout)
    }

    /// Explicit only (`--takeoff-m`): climbs to `altitude_m` above home. ArduPilot needs GUIDED and
    /// armed first; returns when the autopilot accepts, not when it gets there (watch
    /// [`PositionFix::relative_alt_m`]).
    pub fn takeoff(&self, altitude_m: f64, timeout: Duration) -> Result<(), LinkError> {
        let v = self.inner.vehicle()?;
        if !(altitude_m.is_finite() && altitude_m > 0.0) {
            return Err(LinkError::Option {
                name: "takeoff-m",
                expected: "a height > 0 m",
                value: altitude_m.to_string(),
            });
        }
        let home_amsl_m = match (v.autopilot, self.snapshot().position) {
            (Autopilot::Px4, Some(p)) => p.alt_msl_m - p.relative_alt_m,
            (Autopilot::Px4, None) => {
                return Err(self.inner.unsupported("takeoff before a position fix", v.autopilot));
            }
            _ => 0.0,
        };
        let params = codec::takeoff_params(v.autopilot, altitude_m, home_amsl_m);
        self.inner.command(MavCmd::MAV_CMD_NAV_TAKEOFF, params, timeout)
    }

    /// Explicit only (`--on-done rtl`).
    pub fn return_to_launch(&self, timeout: Duration) -> Result<(), LinkError> {
        self.inner.command(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7], timeout)
    }

    /// Explicit only (`--on-done land`): lands where it is.
    pub fn land(&self, timeout: Duration) -> Result<(), LinkError> {
        let v = self.inner.vehicle()?;
        self.inner.command(MavCmd::MAV_CMD_NAV_LAND, codec::land_params(v.autopilot), timeout)
    }

    pub(crate) fn inner(&self) -> Arc<Inner> {
        self.inner.clone()
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.inner.stop.store(true, Ordering::SeqCst);
        self.stop.take();
        for thread in self.threads.drain(..) {
            // A panicked thread has nothing left to clean up.
            let _ = thread.join();
        }
    }
}

impl Inner {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic elsewhere while holding the lock leaves plain data behind; keep flying on it
        // rather than panic on the flight path.
        self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn wait_changed<'a>(&self, state: MutexGuard<'a, State>, for_: Duration) -> MutexGuard<'a, State> {
        match self.changed.wait_timeout(state, for_) {
            Ok((state, _)) => state,
            Err(poisoned) => poisoned.into_inner().0,
        }
    }

    pub(crate) fn clock(&self) -> Clock {
        self.clock
    }

    pub(crate) fn subscribe(&self) -> Receiver<Telemetry> {
        let (tx, rx) = mpsc::channel();
        let mut state = self.lock();
        // A subscriber after the link closed gets a closed channel.
        if state.closed.is_none() {
            state.subscribers.push(tx);
        }
        rx
    }

    fn wait<T>(
        &self,
        timeout: Duration,
        what: &'static str,
        found: impl Fn(&State) -> Option<T>,
    ) -> Result<T, LinkError> {
        let start = Instant::now();
        let mut state = self.lock();
        loop {
            if let Some(found) = found(&state) {
                return Ok(found);
            }
            if let Some(reason) = &state.closed {
                return Err(LinkError::Closed { address: self.address.clone(), reason: reason.clone() });
            }
            let Some(left) = timeout.checked_sub(start.elapsed()).filter(|d| !d.is_zero()) else {
                return Err(LinkError::Timeout {
                    address: self.address.clone(),
                    what,
                    waited_s: timeout.as_secs_f64(),
                    heard: self.heard(&state),
                });
            };
            state = self.wait_changed(state, left);
        }
    }

    /// What was on the link instead, for a timeout's message.
    fn heard(&self, state: &State) -> String {
        let heard: Vec<String> = state.gate.heard().iter().map(u32::to_string).collect();
        let target =
            self.options.target_system.map(|t| format!("; waiting for system {t}")).unwrap_or_default();
        if heard.is_empty() {
            let hint = match self.local_addr {
                Some(local) if self.address.starts_with("udpin") || self.address.starts_with("tcpin") => {
                    format!(": is the autopilot sending to {local}?")
                }
                _ => String::new(),
            };
            format!("nothing valid received{hint}{target}")
        } else if state.gate.vehicle().is_some() {
            format!("the vehicle was found; heard system ids {}{target}", heard.join(", "))
        } else {
            format!("heard no autopilot, only system ids {}{target}", heard.join(", "))
        }
    }

    fn vehicle(&self) -> Result<VehicleInfo, LinkError> {
        self.lock().snapshot.vehicle.ok_or_else(|| LinkError::NoVehicle { address: self.address.clone() })
    }

    fn unsupported(&self, what: &str, autopilot: Autopilot) -> LinkError {
        LinkError::Unsupported { address: self.address.clone(), what: what.to_string(), autopilot }
    }

    /// Logs and queues events for [`Link::drain_events`].
    pub(crate) fn emit(&self, events: impl IntoIterator<Item = Event>) {
        let mut state = self.lock();
        let mut any = false;
        for event in events {
            log(&event);
            state.events.push_back(event);
            any = true;
        }
        if any {
            self.changed.notify_all();
        }
    }

    /// Encodes and sends one message in the current version. `Ok(false)`: no peer yet.
    fn send(&self, msg: &MavMessage) -> io::Result<bool> {
        let version = self.lock().version_out;
        let header = MavHeader {
            system_id: u32::from(self.options.system_id),
            component_id: self.options.component_id,
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
        };
        let mut bytes = Vec::with_capacity(280);
        mavlink::write_versioned_msg(&mut bytes, version, header, msg)
            .map_err(|e| io::Error::other(e.to_string()))?;
        let result = self.writer.send(&bytes);
        let mut state = self.lock();
        match &result {
            Ok(true) => state.snapshot.stats.sent += 1,
            Ok(false) => {}
            Err(_) => state.snapshot.stats.send_failures += 1,
        }
        result
    }

    /// One setpoint to the locked vehicle; the streamer's, gated by its supervisor.
    pub(crate) fn send_setpoint(&self, action: &Action) -> Result<(), LinkError> {
        let v = self.vehicle()?;
        let time_boot_ms = (self.clock.now_s() * 1e3) as u32;
        self.send(&codec::setpoint((v.system_id, v.component_id), time_boot_ms, action))
            .map(|_| ())
            .map_err(|source| LinkError::Send { address: self.address.clone(), source })
    }

    /// COMMAND_LONG, re-sent each second until acknowledged or `timeout`.
    fn command(&self, command: MavCmd, params: [f32; 7], timeout: Duration) -> Result<(), LinkError> {
        let v = self.vehicle()?;
        let name = format!("{command:?}");
        let start = Instant::now();
        let sent_s = self.clock.now_s();
        let mut confirmation = 0u8;
        let mut in_progress = false;
        loop {
            if !in_progress {
                self.send(&codec::command_long((v.system_id, v.component_id), command, params, confirmation))
                    .map_err(|source| LinkError::Send { address: self.address.clone(), source })?;
            }
            let resend = (start.elapsed() + Duration::from_secs(1)).min(timeout);
            let mut state = self.lock();
            loop {
                let ack =
                    state.acks.iter().rev().find(|a| a.command == command && a.time_s >= sent_s).copied();
                match ack.map(|a| a.result) {
                    Some(MavResult::MAV_RESULT_ACCEPTED) => return Ok(()),
                    Some(MavResult::MAV_RESULT_IN_PROGRESS) => in_progress = true,
                    Some(other) => {
                        return Err(LinkError::CommandRefused {
                            address: self.address.clone(),
                            command: name,
                            result: format!("{other:?}"),
                        });
                    }
                    None => {}
                }
                let Some(left) = resend.checked_sub(start.elapsed()).filter(|d| !d.is_zero()) else { break };
                state = self.wait_changed(state, left);
            }
            if start.elapsed() >= timeout {
                return Err(LinkError::CommandTimeout {
                    address: self.address.clone(),
                    command: name,
                    waited_s: timeout.as_secs_f64(),
                });
            }
            confirmation = confirmation.saturating_add(1);
        }
    }

    /// The receiving thread.
    fn receive(self: Arc<Self>, mut reader: Reader) {
        while !self.stop.load(Ordering::SeqCst) {
            match reader.next() {
                Ok(Read1::Idle) => {}
                Ok(Read1::Accepted(stream)) => {
                    if let Err(e) = self.writer.attach(stream) {
                        tracing::warn!("MAVLink {}: cannot use the accepted connection: {e}", self.address);
                    }
                }
                Ok(Read1::Frame(frame)) => self.handle(frame),
                Err(e) => {
                    tracing::warn!("MAVLink {}: reading stopped: {e}", self.address);
                    self.lock().closed = Some(e.to_string());
                    break;
                }
            }
        }
        let mut state = self.lock();
        state.closed.get_or_insert_with(|| "the link was closed".into());
        // Subscribers see their channel close.
        state.subscribers.clear();
        self.changed.notify_all();
    }

    fn handle(&self, frame: transport::Frame) {
        let time_s = self.clock.now_s();
        let version = frame.raw.version();
        let (system_id, component_id, msg_id) =
            (frame.raw.system_id(), frame.raw.component_id(), frame.raw.message_id());
        let mut state = self.lock();
        state.snapshot.stats.frames += 1;
        let msg = match MavMessage::parse(version, msg_id, frame.raw.payload()) {
            Ok(msg) => msg,
            Err(e) => {
                state.snapshot.stats.undecodable += 1;
                tracing::debug!(
                    "MAVLink {}: message {msg_id} from system {system_id} undecodable: {e}",
                    self.address
                );
                return;
            }
        };
        let mut found = None;
        match state.gate.admit(system_id, component_id, &msg, msg_id) {
            Admit::Ignore => return,
            Admit::Stale => {
                state.snapshot.stats.stale += 1;
                tracing::debug!(
                    "MAVLink {}: dropped a duplicated or reordered {}",
                    self.address,
                    msg.message_name()
                );
                return;
            }
            Admit::Foreign { first } => {
                state.snapshot.stats.foreign += 1;
                drop(state);
                if first {
                    self.emit([Event { time_s, kind: EventKind::ForeignSystemRejected { system_id } }]);
                }
                return;
            }
            Admit::Lock => {
                // The gate locks only on a heartbeat, which always decodes.
                let Ok(Some(Telemetry::Heartbeat(hb))) = codec::decode(time_s, &msg) else { return };
                let info = VehicleInfo {
                    system_id: system_id as u8,
                    component_id,
                    autopilot: hb.mode.autopilot,
                    mode: hb.mode,
                    armed: hb.armed,
                    mavlink_version: version_number(version),
                };
                state.snapshot.vehicle = Some(info);
                found = Some((info, state.streams.start(time_s)));
            }
            Admit::Accept => {}
        }
        if let Some(from) = frame.from {
            self.writer.reply_to(from);
        }
        match version {
            MavlinkVersion::V1 => state.snapshot.stats.vehicle_v1 += 1,
            MavlinkVersion::V2 => state.snapshot.stats.vehicle_v2 += 1,
        }
        if self.options.version == ProtocolVersion::Auto {
            state.version_out = version;
        }
        if let MavMessage::COMMAND_ACK(ack) = &msg {
            if ack.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
                state.streams.on_interval_ack(ack.result == MavResult::MAV_RESULT_ACCEPTED);
            }
            state.acks.push_back(Ack { command: ack.command, result: ack.result, time_s });
            if state.acks.len() > 32 {
                state.acks.pop_front();
            }
        }
        match &msg {
            MavMessage::GPS_RAW_INT(g) => state.snapshot.gps = Some(codec::gps_status(time_s, g)),
            MavMessage::SYSTEM_TIME(t) => state.snapshot.system_time = Some(codec::system_time(time_s, t)),
            _ => {}
        }
        match codec::decode(time_s, &msg) {
            Ok(Some(telemetry)) => {
                match telemetry {
                    Telemetry::Heartbeat(h) => state.snapshot.heartbeat = Some(h),
                    Telemetry::Position(p) => {
                        state.snapshot.position = Some(p);
                        state.streams.on_position(time_s);
                    }
                    Telemetry::Attitude(a) => state.snapshot.attitude = Some(a),
                    Telemetry::LocalPosition(l) => state.snapshot.local_position = Some(l),
                }
                state.subscribers.retain(|s| s.send(telemetry).is_ok());
            }
            Ok(None) => {}
            Err(refused) => {
                state.snapshot.stats.refused += 1;
                tracing::debug!("MAVLink {}: {refused}", self.address);
            }
        }
        drop(state);
        self.changed.notify_all();
        if let Some((info, method)) = found {
            let kind = EventKind::VehicleFound {
                system_id: info.system_id,
                component_id,
                mode: info.mode,
                mavlink_version: info.mavlink_version,
            };
            self.emit([Event { time_s, kind }]);
            self.request_streams(time_s, method);
        }
    }

    /// The heartbeat and stream-request thread; ends when `stopped` disconnects.
    fn keep_alive(self: Arc<Self>, stopped: Receiver<()>) {
        let mut next_heartbeat = Instant::now();
        loop {
            if Instant::now() >= next_heartbeat {
                if let Err(e) = self.send(&codec::heartbeat()) {
                    tracing::warn!("MAVLink {}: heartbeat not sent: {e}", self.address);
                }
                next_heartbeat += Duration::from_secs(1);
            }
            let time_s = self.clock.now_s();
            let request = self.lock().streams.poll(time_s);
            if let Some(method) = request {
                self.request_streams(time_s, method);
            }
            match stopped.recv_timeout(Duration::from_millis(100)) {
                Err(RecvTimeoutError::Timeout) => {}
                _ => return,
            }
        }
    }

    fn request_streams(&self, time_s: f64, method: StreamRequest) {
        let Ok(v) = self.vehicle() else { return };
        let target = (v.system_id, v.component_id);
        let rate_hz = self.options.stream_rate_hz;
        let messages: Vec<MavMessage> = match method {
            StreamRequest::MessageInterval => streams::MESSAGES
                .iter()
                .map(|&id| {
                    codec::command_long(
                        target,
                        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                        codec::message_interval_params(id, rate_hz),
                        0,
                    )
                })
                .collect(),
            StreamRequest::DataStream => codec::request_data_streams(target, rate_hz),
        };
        for msg in &messages {
            if let Err(e) = self.send(msg) {
                tracing::warn!("MAVLink {}: stream request not sent: {e}", self.address);
            }
        }
        self.emit([Event { time_s, kind: EventKind::StreamsRequested { method, rate_hz } }]);
    }
}

fn version_number(version: MavlinkVersion) -> u8 {
    match version {
        MavlinkVersion::V1 => 1,
        MavlinkVersion::V2 => 2,
    }
}

/// Failsafes and rejections are warnings; the rest is the flight's ordinary story. Logged under the
/// target `foxhunt::event`, which a program that prints the events itself (the CLI) can silence.
fn log(event: &Event) {
    match event.kind {
        EventKind::ForeignSystemRejected { .. }
        | EventKind::PilotTookOver { .. }
        | EventKind::ResumeDeclined { .. }
        | EventKind::TelemetryLost { .. }
        | EventKind::RadioHold { .. }
        | EventKind::GpsJumpRejected { .. }
        | EventKind::Holding { .. }
        | EventKind::OutsideFence { .. }
        | EventKind::Shutdown => tracing::warn!(target: "foxhunt::event", "{event}"),
        _ => tracing::info!(target: "foxhunt::event", "{event}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodesy::LatLon;
    use crate::mode::arducopter;

    /// What the journal records: a snapshot and each telemetry message, read back unchanged.
    #[test]
    fn snapshots_and_telemetry_round_trip_through_json() {
        let mode = FlightMode::new(Autopilot::ArduPilot, arducopter::GUIDED);
        let position = PositionFix {
            time_s: 3.25,
            time_boot_ms: 123_456,
            lat_lon: LatLon::new("test", 37.4275, -122.1697).unwrap(),
            alt_msl_m: 40.5,
            relative_alt_m: 10.5,
            heading_deg: None,
        };
        let snapshot = Snapshot {
            vehicle: Some(VehicleInfo {
                system_id: 1,
                component_id: 1,
                autopilot: Autopilot::ArduPilot,
                mode,
                armed: true,
                mavlink_version: 2,
            }),
            heartbeat: Some(Heartbeat { time_s: 3.0, mode, armed: true }),
            position: Some(position),
            attitude: Some(Attitude { time_s: 3.2, time_boot_ms: 123_400, yaw_deg: 271.5 }),
            local_position: Some(LocalPosition {
                time_s: 3.2,
                time_boot_ms: 123_400,
                north_m: 1.0,
                east_m: -2.0,
                down_m: -10.0,
            }),
            gps: Some(GpsStatus { time_s: 3.1, fix_type: 3, satellites: Some(12), hdop: Some(0.8) }),
            system_time: Some(SystemTime { time_s: 3.1, unix_time_us: 1_790_000_000_000_000 }),
            stats: LinkStats { frames: 9, vehicle_v2: 9, sent: 4, ..LinkStats::default() },
        };
        let json = serde_json::to_string(&snapshot).unwrap();
        assert_eq!(serde_json::from_str::<Snapshot>(&json).unwrap(), snapshot, "{json}");
        // A snapshot from before GPS and SYSTEM_TIME were kept still reads.
        let mut old: serde_json::Value = serde_json::from_str(&json).unwrap();
        old.as_object_mut().unwrap().retain(|k, _| k != "gps" && k != "system_time");
        let read: Snapshot = serde_json::from_value(old).unwrap();
        assert_eq!((read.gps, read.system_time), (None, None));
        for t in [
            Telemetry::Position(position),
            Telemetry::Heartbeat(Heartbeat { time_s: 1.0, mode, armed: false }),
            Telemetry::Attitude(Attitude { time_s: 1.0, time_boot_ms: 7, yaw_deg: 0.5 }),
        ] {
            let value = serde_json::to_value(t).unwrap();
            assert!(value["kind"].is_string() && value["time_s"].is_f64(), "{value}");
            assert_eq!(serde_json::from_value::<Telemetry>(value).unwrap(), t);
        }
        let value = serde_json::to_value(Telemetry::Position(position)).unwrap();
        assert_eq!(
            (value["kind"].as_str(), value["lat_lon"]["lat_deg"].as_f64()),
            (Some("position"), Some(37.4275))
        );
    }
}
