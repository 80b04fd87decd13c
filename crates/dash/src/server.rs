//! The server: axum on a thread of its own, so the hunt loop never waits on it. The loop hands each
//! tick over with a non-blocking `try_send`; one hub task keeps the state a late viewer needs and
//! fans every message out to each viewer's own short queue, again with `try_send`. A viewer whose
//! queue is full has fallen behind: it is dropped (close code 4008, "too slow") rather than let it
//! hold anything up.

use std::net::{SocketAddr, TcpListener, ToSocketAddrs};
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use axum::Router;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{Path as UrlPath, Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::serve::ListenerExt;
use bytes::Bytes;
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use subtle::ConstantTimeEq;
use tokio::sync::{mpsc, oneshot};

use crate::basemap::Basemap;
use crate::frame::{self, EndJson, EventJson, HelloParts, Setup, TickMeta, TickView};

/// The page, compiled in: the field has no internet.
const PAGE: &str = include_str!("../static/index.html");

/// Messages a viewer may have waiting before it counts as too slow. With the socket's own buffer
/// (`SEND_BUFFER_BYTES`) this is several seconds of ticks at 1 Hz: a phone that briefly loses the
/// hotspot catches up; one that stays away is dropped.
pub const VIEWER_QUEUE: usize = 8;
/// The kernel's send buffer per viewer. Small on purpose: a stale map is worse than a dropped one, and
/// fifty phones must not hold megabytes each.
pub const SEND_BUFFER_BYTES: usize = 256 * 1024;
/// The close code a dropped slow viewer gets.
pub const CLOSE_TOO_SLOW: u16 = 4008;
/// How long a dropped viewer is given to take its close frame.
const CLOSE_GRACE: Duration = Duration::from_secs(20);
/// The biggest message a viewer may send (a seek is a few bytes); a bigger one closes its socket.
pub const MAX_VIEWER_MESSAGE_BYTES: usize = 4096;
/// Ticks the loop may hand over before the hub has taken them; beyond that a tick is not shown (and
/// counted), never waited for.
const HUB_QUEUE: usize = 256;

/// Where and how to serve.
#[derive(Debug, Clone, Default)]
pub struct DashConfig {
    /// `HOST:PORT`; port 0 picks a free one.
    pub bind: String,
    /// Required on every request when set; required to bind beyond loopback.
    pub token: Option<String>,
    /// An MBTiles file of raster tiles.
    pub basemap: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum DashError {
    #[error("{bind:?}: expected HOST:PORT, e.g. 127.0.0.1:8080 ({why})")]
    Address { bind: String, why: String },
    #[error(
        "{bind}: serving the live map beyond this machine (not loopback) needs a token, so that only your team can see it: add --dash-token T"
    )]
    NeedsToken { bind: String },
    #[error(
        "--dash-token: expected at least 8 characters from A-Z a-z 0-9 . _ ~ - (it goes in the page's address)"
    )]
    BadToken,
    #[error("cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error(transparent)]
    Basemap(#[from] crate::basemap::BasemapError),
    #[error("starting the dashboard's thread: {0}")]
    Thread(std::io::Error),
}

/// What the server has seen; for the operator's closing line and for tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Viewers connected now.
    pub viewers: usize,
    /// Viewers that ever connected.
    pub joined: u64,
    /// Viewers dropped for falling behind.
    pub dropped_slow: u64,
    /// Messages from viewers that were not a valid request (ignored).
    pub ignored_messages: u64,
    /// Belief frames sent to the hub (live) or recorded (replay).
    pub frames: u64,
    /// Ticks the loop handed over that the hub had no room for (not shown; never waited for).
    pub ticks_not_shown: u64,
    /// The last belief frame's size, bytes.
    pub last_frame_bytes: usize,
}

/// `Stats` behind a lock, with a condition variable so a test can wait for a count without sleeping.
/// The one count the loop's thread keeps is an atomic: the loop never takes a lock the
/// idle-priority server might hold.
#[derive(Default)]
struct StatsCell {
    stats: Mutex<Stats>,
    changed: Condvar,
    ticks_not_shown: std::sync::atomic::AtomicU64,
}

impl StatsCell {
    fn update(&self, f: impl FnOnce(&mut Stats)) {
        f(&mut self.stats.lock().unwrap_or_else(PoisonError::into_inner));
        self.changed.notify_all();
    }

    fn get(&self) -> Stats {
        let mut stats = *self.stats.lock().unwrap_or_else(PoisonError::into_inner);
        stats.ticks_not_shown = self.ticks_not_shown.load(std::sync::atomic::Ordering::Relaxed);
        stats
    }
}

/// A hunt recorded for replay: every tick's frame, built with the same encoder as a live one.
pub struct Recording {
    /// Where the hunt's frame sits on the Earth (the ticks' lat/lon).
    frame: Option<foxhunt_core::LocalFrame>,
    ticks: Vec<TickMeta>,
    frames: Vec<Bytes>,
    events: Vec<EventJson>,
    end: Option<EndJson>,
}

impl Recording {
    pub fn new(frame: Option<foxhunt_core::LocalFrame>) -> Self {
        Self { frame, ticks: Vec::new(), frames: Vec::new(), events: Vec::new(), end: None }
    }

    pub fn push_tick(&mut self, view: &TickView<'_>) {
        let meta = TickMeta::of(view, self.frame.as_ref());
        let json = serde_json::to_string(&meta).expect("a tick holds only numbers and strings");
        self.frames.push(frame::encode(&json, view.belief.mass()));
        self.ticks.push(meta);
    }

    pub fn push_event(&mut self, t_s: f64, kind: &str, text: &str) {
        self.events.push(EventJson::new(t_s, kind, text));
    }

    pub fn set_end(&mut self, t_s: f64, end: &str) {
        self.end = Some(EndJson::new(t_s, end));
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// The running dashboard. Dropping it stops the server.
pub struct Dashboard {
    local_addr: SocketAddr,
    token: Option<String>,
    hub: mpsc::Sender<HubMsg>,
    /// Mass buffers the hub has finished with, reused so that handing a tick over copies into memory
    /// already mapped (a fresh 460 kB buffer a tick costs page faults on the loop's thread).
    spare: Mutex<std::sync::mpsc::Receiver<Vec<f64>>>,
    frame: Option<foxhunt_core::LocalFrame>,
    stats: Arc<StatsCell>,
    shutdown: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Dashboard {
    /// Serves the live map of a hunt that is about to start.
    pub fn start(config: &DashConfig, setup: Setup) -> Result<Self, DashError> {
        Self::serve(config, setup, None)
    }

    /// Serves a recorded hunt, with a time slider.
    pub fn replay(config: &DashConfig, setup: Setup, recording: Recording) -> Result<Self, DashError> {
        Self::serve(config, setup, Some(recording))
    }

    fn serve(config: &DashConfig, setup: Setup, recording: Option<Recording>) -> Result<Self, DashError> {
        let listener = bind(config)?;
        let local_addr = listener.local_addr().map_err(DashError::Thread)?;
        let basemap = config.basemap.as_deref().map(Basemap::open).transpose()?.map(Arc::new);
        let stats = Arc::new(StatsCell::default());
        let (hub_tx, hub_rx) = mpsc::channel(HUB_QUEUE);
        let (spare_tx, spare_rx) = std::sync::mpsc::channel();
        let (shutdown_tx, shutdown_rx) = oneshot::channel();
        let frame = setup.frame;
        let replay = recording.map(|r| {
            stats.update(|s| {
                s.frames = r.frames.len() as u64;
                s.last_frame_bytes = r.frames.last().map_or(0, Bytes::len);
            });
            let hello = HelloParts {
                setup: &setup,
                replay: true,
                basemap: basemap.as_deref().map(Basemap::info),
                ticks: &r.ticks,
                events: &r.events,
                end: r.end.as_ref(),
            }
            .to_json();
            Arc::new(Replay { hello: hello.into(), frames: r.frames })
        });
        let hub = Hub {
            hello_setup: setup,
            basemap_info: basemap.as_deref().map(|b| b.info().clone()),
            ticks: Vec::new(),
            events: Vec::new(),
            end: None,
            last_frame: None,
            viewers: Vec::new(),
            stats: stats.clone(),
            spare: spare_tx,
        };
        let app = AppState {
            hub: hub_tx.clone(),
            replay,
            basemap,
            token: config.token.clone().map(Arc::from),
            stats: stats.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("dashboard".into())
            .spawn(move || run(listener, app, hub, hub_rx, shutdown_rx))
            .map_err(DashError::Thread)?;
        Ok(Self {
            local_addr,
            token: config.token.clone(),
            hub: hub_tx,
            spare: Mutex::new(spare_rx),
            frame,
            stats,
            shutdown: Some(shutdown_tx),
            thread: Some(thread),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The page's address, with the token when there is one.
    pub fn url(&self) -> String {
        let token = self.token.as_ref().map_or(String::new(), |t| format!("?token={t}"));
        format!("http://{}/{token}", self.local_addr)
    }

    /// Hands one tick to the dashboard. Never blocks: when the hub is behind, the tick is not shown
    /// (and counted).
    pub fn publish_tick(&self, view: &TickView<'_>) {
        let meta = TickMeta::of(view, self.frame.as_ref());
        let mut mass = self.spare.try_lock().ok().and_then(|spare| spare.try_recv().ok()).unwrap_or_default();
        mass.clear();
        mass.extend_from_slice(view.belief.mass());
        self.offer(HubMsg::Tick(Box::new((meta, mass))));
    }

    /// An event (failsafe, mode change, a refused observation), as printed.
    pub fn publish_event(&self, t_s: f64, kind: &str, text: &str) {
        self.offer(HubMsg::Event(EventJson::new(t_s, kind, text)));
    }

    /// The hunt's end: the page shows the final state as final.
    pub fn publish_end(&self, t_s: f64, end: &str) {
        self.offer(HubMsg::End(EndJson::new(t_s, end)));
    }

    fn offer(&self, msg: HubMsg) {
        if self.hub.try_send(msg).is_err() {
            self.stats.ticks_not_shown.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }

    pub fn stats(&self) -> Stats {
        self.stats.get()
    }

    /// Waits until `done` holds for the stats, or `timeout` passes; returns the last stats seen.
    pub fn wait_for(&self, done: impl Fn(&Stats) -> bool, timeout: Duration) -> Result<Stats, Stats> {
        let deadline = Instant::now() + timeout;
        let mut stats = self.stats.stats.lock().unwrap_or_else(PoisonError::into_inner);
        while !done(&stats) {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                drop(stats);
                return Err(self.stats.get());
            }
            stats = self.stats.changed.wait_timeout(stats, left).unwrap_or_else(PoisonError::into_inner).0;
        }
        drop(stats);
        Ok(self.stats.get())
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl DashConfig {
    /// Checks the address and the token as `Dashboard::start` will, without binding: the address
    /// parses, a token is sound, and an address beyond loopback has one. The first address it names.
    pub fn check(&self) -> Result<SocketAddr, DashError> {
        let bind = &self.bind;
        let address_error = |why: String| DashError::Address { bind: bind.clone(), why };
        let addrs: Vec<SocketAddr> =
            bind.to_socket_addrs().map_err(|e| address_error(e.to_string()))?.collect();
        let addr = *addrs.first().ok_or_else(|| address_error("it names no address".into()))?;
        if let Some(token) = &self.token
            && !valid_token(token)
        {
            return Err(DashError::BadToken);
        }
        if self.token.is_none() && addrs.iter().any(|a| !a.ip().is_loopback()) {
            return Err(DashError::NeedsToken { bind: bind.clone() });
        }
        Ok(addr)
    }
}

/// Binds `config.bind`, refusing an address beyond loopback without a token.
fn bind(config: &DashConfig) -> Result<TcpListener, DashError> {
    let addr = config.check()?;
    let listener = TcpListener::bind(addr).map_err(|source| DashError::Bind { addr, source })?;
    listener.set_nonblocking(true).map_err(|source| DashError::Bind { addr, source })?;
    Ok(listener)
}

fn valid_token(token: &str) -> bool {
    token.len() >= 8 && token.bytes().all(|b| b.is_ascii_alphanumeric() || b"._~-".contains(&b))
}

struct Replay {
    hello: Utf8Bytes,
    frames: Vec<Bytes>,
}

#[derive(Clone)]
struct AppState {
    hub: mpsc::Sender<HubMsg>,
    replay: Option<Arc<Replay>>,
    basemap: Option<Arc<Basemap>>,
    token: Option<Arc<str>>,
    stats: Arc<StatsCell>,
}

fn run(
    listener: TcpListener,
    app: AppState,
    hub: Hub,
    hub_rx: mpsc::Receiver<HubMsg>,
    shutdown: oneshot::Receiver<()>,
) {
    idle_priority();
    let runtime = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!("the dashboard could not start its runtime: {e}");
            return;
        }
    };
    runtime.block_on(async move {
        let listener = match tokio::net::TcpListener::from_std(listener) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!("the dashboard could not listen: {e}");
                return;
            }
        };
        let listener = listener.tap_io(|tcp| {
            let _ = tcp.set_nodelay(true);
            let _ = socket2::SockRef::from(&*tcp).set_send_buffer_size(SEND_BUFFER_BYTES);
        });
        tokio::spawn(hub.run(hub_rx));
        let token = app.token.clone();
        let router = Router::new()
            .route("/", get(page))
            .route("/ws", get(websocket))
            .route("/tiles/{z}/{x}/{y}", get(tile))
            .layer(middleware::from_fn_with_state(token, check_token))
            .with_state(app);
        tokio::select! {
            result = axum::serve(listener, router) => {
                if let Err(e) = result {
                    tracing::error!("the dashboard stopped: {e}");
                }
            }
            _ = shutdown => {}
        }
    });
    // Open WebSockets are cut rather than waited for: the process is ending.
    runtime.shutdown_timeout(Duration::from_millis(200));
}

/// The dashboard's thread runs only when nothing else wants the CPU (Linux `SCHED_IDLE`): on a one- or
/// two-core companion computer, encoding a frame must never delay the hunt loop or the radio. A map
/// that lags under full load is the right trade; a hunt that lags is not.
fn idle_priority() {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::{
            NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy, set_thread_priority_and_policy,
            thread_native_id,
        };
        let idle = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle);
        if let Err(e) = set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, idle) {
            tracing::warn!("the dashboard runs at normal priority ({e:?})");
        }
    }
}

#[derive(Deserialize)]
struct TokenQuery {
    token: Option<String>,
}

/// Every request carries the token, when there is one: `?token=T` (the page's way) or
/// `Authorization: Bearer T`. Compared in constant time.
async fn check_token(State(token): State<Option<Arc<str>>>, request: Request, next: Next) -> Response {
    let Some(expected) = token else { return next.run(request).await };
    let from_query =
        axum::extract::Query::<TokenQuery>::try_from_uri(request.uri()).ok().and_then(|q| q.0.token);
    let from_header = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::to_string);
    let matches = |given: &Option<String>| {
        given.as_deref().is_some_and(|g| bool::from(g.as_bytes().ct_eq(expected.as_bytes())))
    };
    if matches(&from_query) || matches(&from_header) {
        next.run(request).await
    } else {
        (
            StatusCode::UNAUTHORIZED,
            [(header::WWW_AUTHENTICATE, "Bearer")],
            "foxhunt live map: this address needs its token; open it as http://HOST:PORT/?token=YOUR_TOKEN (the --dash-token given to foxhunt)\n",
        )
            .into_response()
    }
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

async fn tile(State(app): State<AppState>, UrlPath((z, x, y)): UrlPath<(u8, u32, String)>) -> Response {
    // Web maps ask for `{y}.png`; accept the row with or without an extension.
    let y = y.split('.').next().and_then(|y| y.parse::<u32>().ok());
    let (Some(basemap), Some(y)) = (app.basemap, y) else {
        return StatusCode::NOT_FOUND.into_response();
    };
    match basemap.tile(z, x, y) {
        Ok(Some(bytes)) => ([(header::CONTENT_TYPE, basemap.content_type())], bytes).into_response(),
        Ok(None) => StatusCode::NOT_FOUND.into_response(),
        Err(e) => {
            tracing::warn!("basemap tile {z}/{x}/{y}: {e}");
            StatusCode::INTERNAL_SERVER_ERROR.into_response()
        }
    }
}

async fn websocket(State(app): State<AppState>, upgrade: WebSocketUpgrade) -> Response {
    upgrade
        .max_message_size(MAX_VIEWER_MESSAGE_BYTES)
        .max_frame_size(MAX_VIEWER_MESSAGE_BYTES)
        .on_upgrade(move |socket| viewer(socket, app))
}

/// One viewer: its queue is filled by the hub (live) or by its own seeks (replay) and drained into the
/// socket; what it sends is read, and anything but a seek is ignored.
async fn viewer(socket: WebSocket, app: AppState) {
    let (queue_tx, mut queue) = mpsc::channel::<Message>(VIEWER_QUEUE);
    let (kick_tx, mut kicked) = oneshot::channel::<()>();
    // In replay nobody kicks; the sender lives as long as the viewer so the writer never sees it gone.
    let mut _unused_kick = None;
    match &app.replay {
        Some(replay) => {
            _unused_kick = Some(kick_tx);
            let _ = queue_tx.try_send(Message::Text(replay.hello.clone()));
            app.stats.update(|s| {
                s.viewers += 1;
                s.joined += 1;
            });
        }
        None => {
            if app.hub.send(HubMsg::Join { queue: queue_tx.clone(), kick: kick_tx }).await.is_err() {
                return;
            }
        }
    }
    let leave = queue_tx.clone();
    let (mut sink, mut stream) = socket.split();
    let reader = {
        let (app, queue_tx) = (app.clone(), queue_tx);
        async move {
            while let Some(Ok(msg)) = stream.next().await {
                match msg {
                    Message::Text(text) => {
                        if !answer(&app, &queue_tx, text.as_str()) {
                            app.stats.update(|s| s.ignored_messages += 1);
                        }
                    }
                    Message::Binary(_) => app.stats.update(|s| s.ignored_messages += 1),
                    Message::Close(_) => break,
                    Message::Ping(_) | Message::Pong(_) => {}
                }
            }
        }
    };
    let writer = async {
        loop {
            tokio::select! {
                biased;
                // Err: the hub has gone (the server is stopping), which is no fault of the viewer's.
                kick = &mut kicked => return kick.is_ok(),
                msg = queue.recv() => {
                    let Some(msg) = msg else { return false };
                    tokio::select! {
                        biased;
                        kick = &mut kicked => return kick.is_ok(),
                        sent = sink.send(msg) => if sent.is_err() { return false },
                    }
                }
            }
        }
    };
    let too_slow = tokio::select! {
        too_slow = writer => too_slow,
        () = reader => false,
    };
    if too_slow {
        let close = CloseFrame {
            code: CLOSE_TOO_SLOW,
            reason: "too slow: this viewer fell behind the hunt and was dropped; reconnect to catch up"
                .into(),
        };
        let _ = tokio::time::timeout(CLOSE_GRACE, sink.send(Message::Close(Some(close)))).await;
    }
    if app.replay.is_some() {
        app.stats.update(|s| s.viewers -= 1);
    } else if !too_slow {
        let _ = app.hub.send(HubMsg::Leave { queue: leave }).await;
    }
}

/// A viewer's request: `{"seek": N}` in replay. Whether it was one.
fn answer(app: &AppState, queue: &mpsc::Sender<Message>, text: &str) -> bool {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Seek {
        seek: usize,
    }
    let Some(replay) = &app.replay else { return false };
    let Ok(Seek { seek }) = serde_json::from_str::<Seek>(text) else { return false };
    let Some(frame) = replay.frames.get(seek) else { return false };
    // A viewer that seeks faster than it reads misses frames it has already moved past.
    let _ = queue.try_send(Message::Binary(frame.clone()));
    true
}

enum HubMsg {
    Tick(Box<(TickMeta, Vec<f64>)>),
    Event(EventJson),
    End(EndJson),
    Join {
        queue: mpsc::Sender<Message>,
        kick: oneshot::Sender<()>,
    },
    /// A viewer closed its socket (the one with this queue).
    Leave {
        queue: mpsc::Sender<Message>,
    },
}

struct Viewer {
    queue: mpsc::Sender<Message>,
    kick: oneshot::Sender<()>,
}

/// The live state and the viewers. One task owns it, so a viewer's `hello` and the frames after it
/// arrive in order, with none missed between them.
struct Hub {
    hello_setup: Setup,
    basemap_info: Option<crate::basemap::Info>,
    ticks: Vec<TickMeta>,
    events: Vec<EventJson>,
    end: Option<EndJson>,
    last_frame: Option<Bytes>,
    viewers: Vec<Viewer>,
    stats: Arc<StatsCell>,
    spare: std::sync::mpsc::Sender<Vec<f64>>,
}

impl Hub {
    async fn run(mut self, mut rx: mpsc::Receiver<HubMsg>) {
        while let Some(msg) = rx.recv().await {
            match msg {
                HubMsg::Tick(tick) => {
                    let (meta, mass) = *tick;
                    let json = serde_json::to_string(&meta).expect("a tick holds only numbers and strings");
                    let frame = frame::encode(&json, &mass);
                    let _ = self.spare.send(mass);
                    self.stats.update(|s| {
                        s.frames += 1;
                        s.last_frame_bytes = frame.len();
                    });
                    self.ticks.push(meta);
                    self.last_frame = Some(frame.clone());
                    self.broadcast(Message::Binary(frame));
                }
                HubMsg::Event(event) => {
                    let text =
                        serde_json::to_string(&event).expect("an event holds only numbers and strings");
                    self.events.push(event);
                    self.broadcast(Message::Text(text.into()));
                }
                HubMsg::End(end) => {
                    let text = serde_json::to_string(&end).expect("the end holds only numbers and strings");
                    self.end = Some(end);
                    self.broadcast(Message::Text(text.into()));
                }
                HubMsg::Join { queue, kick } => self.join(queue, kick),
                HubMsg::Leave { queue } => {
                    let before = self.viewers.len();
                    self.viewers.retain(|v| !v.queue.same_channel(&queue));
                    let left = before - self.viewers.len();
                    self.stats.update(|s| s.viewers -= left);
                }
            }
        }
    }

    fn join(&mut self, queue: mpsc::Sender<Message>, kick: oneshot::Sender<()>) {
        let hello = HelloParts {
            setup: &self.hello_setup,
            replay: false,
            basemap: self.basemap_info.as_ref(),
            ticks: &self.ticks,
            events: &self.events,
            end: self.end.as_ref(),
        }
        .to_json();
        // A new queue has room for both.
        let _ = queue.try_send(Message::Text(hello.into()));
        if let Some(frame) = &self.last_frame {
            let _ = queue.try_send(Message::Binary(frame.clone()));
        }
        self.viewers.push(Viewer { queue, kick });
        self.stats.update(|s| {
            s.viewers += 1;
            s.joined += 1;
        });
    }

    /// Offers `msg` to every viewer; a viewer with a full queue is dropped and told why, one that has
    /// gone is forgotten.
    fn broadcast(&mut self, msg: Message) {
        let (mut slow, mut gone) = (0, 0);
        let viewers = std::mem::take(&mut self.viewers);
        for viewer in viewers {
            match viewer.queue.try_send(msg.clone()) {
                Ok(()) => self.viewers.push(viewer),
                Err(mpsc::error::TrySendError::Full(_)) => {
                    let _ = viewer.kick.send(());
                    slow += 1;
                }
                Err(mpsc::error::TrySendError::Closed(_)) => gone += 1,
            }
        }
        if slow + gone > 0 {
            self.stats.update(|s| {
                s.viewers -= slow + gone;
                s.dropped_slow += slow as u64;
            });
        }
    }
}
