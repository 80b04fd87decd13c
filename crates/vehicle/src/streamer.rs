//! The setpoint streamer: the hunt decides once per measurement period, the streamer re-sends the
//! current decision at `rate_hz` (10 Hz) until the next one. PX4 drops out of OFFBOARD below 2 Hz
//! and ArduPilot's GUIDED stops after 3 s without a setpoint, so a slow planner must not starve the
//! autopilot; and every single send is first put to the [`Supervisor`], so a mode change or a stale
//! telemetry stream stops setpoints at the next tick (100 ms), not at the next decision.
//!
//! Its thread owns the safety state: it feeds telemetry from the link into the [`PoseHistory`] (which
//! rejects GPS jumps) and the supervisor as it arrives, and at each tick sends what the supervisor
//! says, through the fence guard.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxhunt_core::{Action, ConfigError, Geofence, Ne, Pose};
use serde::{Deserialize, Serialize};

use crate::event::{Event, EventKind};
use crate::fence_guard::{FenceConfig, FenceGuard};
use crate::geodesy::LocalFrame;
use crate::link::{Inner, Link, Telemetry};
use crate::pose_history::{FixRejected, PoseError, PoseHistory, PoseHistoryConfig};
use crate::supervisor::{Output, Plan, RadioState, Supervisor, SupervisorConfig};

/// A GLOBAL_POSITION_INT heading stands in for ATTITUDE's yaw only when no ATTITUDE came this long.
const ATTITUDE_STALE_S: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamerConfig {
    /// Setpoints per second; at least 5.
    pub rate_hz: f64,
    pub supervisor: SupervisorConfig,
    pub fence: FenceConfig,
    pub pose: PoseHistoryConfig,
}

impl Default for StreamerConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            supervisor: SupervisorConfig::default(),
            fence: FenceConfig::default(),
            pose: PoseHistoryConfig::default(),
        }
    }
}

struct Core {
    supervisor: Supervisor,
    history: PoseHistory,
    frame: LocalFrame,
    last_attitude_s: Option<f64>,
}

/// One setpoint as it went out, with the fix the fence judged it against: what the journal needs to
/// show, afterwards, that every command obeyed the fence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SentSetpoint {
    /// When it was sent, on the link's clock.
    pub time_s: f64,
    pub action: Action,
    /// PX4's zero-velocity keepalive outside OFFBOARD, not a command.
    pub keepalive: bool,
    /// The latest accepted fix when it was decided: its arrival time and the local position it gave.
    pub fix: Option<(f64, Ne)>,
}

struct Shared {
    core: Mutex<Core>,
    link: Arc<Inner>,
    stop: AtomicBool,
    sent: AtomicU64,
    watchers: Mutex<Vec<Sender<SentSetpoint>>>,
}

/// The streamer's pose history, readable from any thread (`Streamer::poses`).
#[derive(Clone)]
pub struct Poses {
    shared: Arc<Shared>,
}

impl Poses {
    /// The aircraft's pose at `time_s` on the link's clock.
    pub fn pose_at(&self, time_s: f64) -> Result<Pose, PoseError> {
        self.shared.lock().history.pose_at(time_s)
    }
}

/// Streams setpoints to the link's vehicle until dropped or shut down.
pub struct Streamer {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Streamer {
    /// Starts streaming for a hunt over `area` (local frame `frame`), fenced by `area` plus
    /// `config.fence.margin_m`. Sends nothing until the first [`Streamer::update`], GUIDED /
    /// OFFBOARD and a fresh fix, except PX4's zero-velocity OFFBOARD keepalive (see
    /// [`Supervisor`](crate::Supervisor)).
    pub fn start(
        link: &Link,
        frame: LocalFrame,
        area: Geofence,
        config: &StreamerConfig,
    ) -> Result<Self, ConfigError> {
        if !(config.rate_hz.is_finite() && (5.0..=50.0).contains(&config.rate_hz)) {
            return Err(ConfigError::new("setpoint-rate-hz", "a rate in [5, 50] Hz", config.rate_hz));
        }
        config.pose.validate()?;
        let fence = FenceGuard::new(area, &config.fence)?;
        let shared = Arc::new(Shared {
            core: Mutex::new(Core {
                supervisor: Supervisor::new(config.supervisor, fence)?,
                history: PoseHistory::new(config.pose),
                frame,
                last_attitude_s: None,
            }),
            link: link.inner(),
            stop: AtomicBool::new(false),
            sent: AtomicU64::new(0),
            watchers: Mutex::new(Vec::new()),
        });
        let telemetry = shared.link.subscribe();
        // What the link already knows counts from the start: without it, commanding would wait
        // for the next heartbeat, up to a second. Arriving again on the channel is harmless.
        let known = link.snapshot();
        for t in [
            known.heartbeat.map(Telemetry::Heartbeat),
            known.attitude.map(Telemetry::Attitude),
            known.position.map(Telemetry::Position),
        ]
        .into_iter()
        .flatten()
        {
            shared.feed(t);
        }
        let period = Duration::from_secs_f64(1.0 / config.rate_hz);
        let running = shared.clone();
        let thread = std::thread::Builder::new()
            .name("setpoints".into())
            .spawn(move || running.run(telemetry, period))
            .map_err(|e| ConfigError::new("setpoint thread", "a thread to start", e))?;
        Ok(Self { shared, thread: Some(thread) })
    }

    /// This measurement period's radio state and the hunt's decision; the decision is streamed
    /// until the next call.
    pub fn update(&self, radio: RadioState, plan: Plan) {
        let time_s = self.shared.link.clock().now_s();
        let mut core = self.shared.lock();
        let mut events = core.supervisor.on_radio(time_s, radio);
        events.extend(core.supervisor.on_plan(time_s, plan));
        drop(core);
        self.shared.link.emit(events);
    }

    /// The aircraft's pose at `time_s` on the link's clock (a radio window's mid-time).
    pub fn pose_at(&self, time_s: f64) -> Result<Pose, PoseError> {
        self.shared.lock().history.pose_at(time_s)
    }

    /// A shareable view of the pose history, for readers on other threads (the virtual radio, which
    /// synthesises each sample block from the aircraft's pose at that instant).
    pub fn poses(&self) -> Poses {
        Poses { shared: self.shared.clone() }
    }

    /// The pose now (the latest, held for at most `pose.max_extrapolation_s`).
    pub fn pose_now(&self) -> Result<Pose, PoseError> {
        self.pose_at(self.shared.link.clock().now_s())
    }

    /// Setpoints sent so far.
    pub fn sent(&self) -> u64 {
        self.shared.sent.load(Ordering::Relaxed)
    }

    /// Every setpoint sent from now on, with the fix it was fenced against. The channel closes when
    /// the streamer stops.
    pub fn subscribe_sent(&self) -> Receiver<SentSetpoint> {
        let (tx, rx) = mpsc::channel();
        self.shared.watchers.lock().unwrap_or_else(|poisoned| poisoned.into_inner()).push(tx);
        rx
    }

    /// Ctrl-C / SIGTERM or the end: zero velocity for `shutdown_hold_s` (if foxhunt has the
    /// aircraft at all), then silence. Blocks until done.
    pub fn shutdown(mut self) {
        let time_s = self.shared.link.clock().now_s();
        let events = self.shared.lock().supervisor.on_shutdown(time_s);
        self.shared.link.emit(events);
        if let Some(thread) = self.thread.take() {
            // A panicked streamer has sent its last setpoint already.
            let _ = thread.join();
        }
    }
}

impl Drop for Streamer {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Core> {
        self.core.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn run(&self, telemetry: Receiver<Telemetry>, period: Duration) {
        self.stream(telemetry, period);
        // Watchers see their channel close.
        self.watchers.lock().unwrap_or_else(|poisoned| poisoned.into_inner()).clear();
    }

    fn stream(&self, telemetry: Receiver<Telemetry>, period: Duration) {
        let mut next_tick = Instant::now();
        let mut send_failed = false;
        while !self.stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            if now >= next_tick {
                // Whatever arrived before this tick counts for it: a heartbeat reporting LOITER a
                // millisecond ago stops this very setpoint.
                while let Ok(t) = telemetry.try_recv() {
                    self.feed(t);
                }
                let time_s = self.link.clock().now_s();
                let mut core = self.lock();
                let (output, events) = core.supervisor.output(time_s);
                let finished = core.supervisor.is_finished(time_s);
                let fix = core.supervisor.last_fix();
                drop(core);
                self.link.emit(events);
                if let Some(action) = output.setpoint() {
                    match self.link.send_setpoint(&action) {
                        Ok(()) => {
                            self.sent.fetch_add(1, Ordering::Relaxed);
                            send_failed = false;
                            let keepalive = output == Output::Keepalive;
                            self.tell(SentSetpoint { time_s, action, keepalive, fix });
                        }
                        Err(e) if !send_failed => {
                            tracing::warn!("{e}");
                            send_failed = true;
                        }
                        Err(_) => {}
                    }
                }
                if finished {
                    return;
                }
                while next_tick <= now {
                    next_tick += period;
                }
            }
            match telemetry.recv_timeout(next_tick.saturating_duration_since(Instant::now())) {
                Ok(t) => self.feed(t),
                Err(RecvTimeoutError::Timeout) => {}
                // The link closed: nothing more can be sent anyway.
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
    }

    fn tell(&self, sent: SentSetpoint) {
        let mut watchers = self.watchers.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        watchers.retain(|w| w.send(sent).is_ok());
    }

    fn feed(&self, telemetry: Telemetry) {
        let mut guard = self.lock();
        let core = &mut *guard;
        let events = match telemetry {
            Telemetry::Heartbeat(h) => core.supervisor.on_heartbeat(h.time_s, h.mode),
            Telemetry::Position(p) => {
                let pos = core.frame.to_ne(p.lat_lon);
                match core.history.push_position(p.time_s, pos) {
                    Ok(()) => {
                        let attitude_stale =
                            core.last_attitude_s.is_none_or(|t| p.time_s - t > ATTITUDE_STALE_S);
                        if let (Some(heading_deg), true) = (p.heading_deg, attitude_stale) {
                            // Only fails for a time not after the last heading: then ATTITUDE has it.
                            let _ = core.history.push_heading(p.time_s, heading_deg);
                        }
                        core.supervisor.on_fix(p.time_s, pos)
                    }
                    Err(FixRejected::Jump { distance_m, dt_s, speed_mps }) => vec![Event {
                        time_s: p.time_s,
                        kind: EventKind::GpsJumpRejected { distance_m, dt_s, speed_mps },
                    }],
                    Err(other) => {
                        tracing::debug!("position fix not used: {other}");
                        Vec::new()
                    }
                }
            }
            Telemetry::Attitude(a) => {
                if core.history.push_heading(a.time_s, a.yaw_deg).is_ok() {
                    core.last_attitude_s = Some(a.time_s);
                }
                Vec::new()
            }
            Telemetry::LocalPosition(_) => Vec::new(),
        };
        drop(guard);
        self.link.emit(events);
    }
}
